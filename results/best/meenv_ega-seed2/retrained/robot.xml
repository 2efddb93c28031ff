<mujoco model="best-id-639">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="120" diaginertia="15.299999999999994 19.799999999999994 33.29999999999999" quat="0 0.7071067811865475 0.7071067811865476 0" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="0.45 -9.25185853854297e-18 0" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_connector" type="box" size="0.15 0.15 0.15" pos="0.15000000000000002 -9.25185853854297e-18 0" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0" />
      <geom name="module_2_energy" type="box" size="0.15 0.15 0.15" pos="0.45 0.3 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_3_energy" type="box" size="0.15 0.15 0.15" pos="0.15000000000000002 -0.3 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_4_propulsion" type="box" size="0.15 0.15 0.15" pos="0.45 0.6 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_5_propulsion" type="box" size="0.15 0.15 0.15" pos="0.15000000000000002 -0.6 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_6_connector" type="box" size="0.15 0.15 0.15" pos="-0.14999999999999997 -9.25185853854297e-18 0" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0" />
      <geom name="module_7_energy" type="box" size="0.15 0.15 0.15" pos="-0.14999999999999997 -0.3 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_8_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.14999999999999997 -0.6 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_9_auxiliary" type="box" size="0.15 0.15 0.15" pos="-0.4499999999999999 -9.25185853854297e-18 0" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
      <geom name="module_10_energy" type="box" size="0.15 0.15 0.15" pos="-0.4499999999999999 0.3 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_11_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.4499999999999999 0.6 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <site name="thruster_4" size="0.015" pos="0.45 0.75 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
      <site name="thruster_5" size="0.015" pos="0.15000000000000002 -0.75 0" quat="0.7071067811865475 0.7071067811865475 0 0" />
      <site name="thruster_8" size="0.015" pos="-0.14999999999999997 -0.75 0" quat="0.7071067811865475 0.7071067811865475 0 0" />
      <site name="thruster_11" size="0.015" pos="-0.4499999999999999 0.75 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
    </body>
    <body name="evader" pos="3 0 0">
      <freejoint name="evader_free" />
      <inertial pos="0 0 0" mass="150" diaginertia="15 15 15" />
      <geom name="evader" type="sphere" size="0.5" rgba="0.7 0.3 0.8 1" contype="0" conaffinity="0" />
    </body>
  </worldbody>
  <actuator>
    <general name="thrust_4" site="thruster_4" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_5" site="thruster_5" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_8" site="thruster_8" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_11" site="thruster_11" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
