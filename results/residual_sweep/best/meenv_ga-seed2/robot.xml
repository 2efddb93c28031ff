<mujoco model="best-id-811">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="100" diaginertia="5.021689992303419 23.71831000769658 27.24" quat="0 -0.4765852915204037 0.8791282386014067 0" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="0.39 0.14999999999999997 0" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_energy" type="box" size="0.15 0.15 0.15" pos="0.09000000000000002 0.14999999999999997 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_2_energy" type="box" size="0.15 0.15 0.15" pos="0.09000000000000002 -0.15000000000000002 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_3_auxiliary" type="box" size="0.15 0.15 0.15" pos="-0.20999999999999996 0.14999999999999997 0" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
      <geom name="module_4_energy" type="box" size="0.15 0.15 0.15" pos="-0.20999999999999996 -0.15000000000000002 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_5_energy" type="box" size="0.15 0.15 0.15" pos="-0.20999999999999996 -0.45 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_6_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.20999999999999996 -0.75 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_7_energy" type="box" size="0.15 0.15 0.15" pos="0.39 0.44999999999999996 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_8_propulsion" type="box" size="0.15 0.15 0.15" pos="0.39 0.75 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_9_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.5099999999999999 -0.15000000000000002 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <site name="thruster_6" size="0.015" pos="-0.20999999999999996 -0.8999999999999999 0" quat="0.7071067811865475 0.7071067811865475 0 0" />
      <site name="thruster_8" size="0.015" pos="0.39 0.8999999999999999 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
      <site name="thruster_9" size="0.015" pos="-0.6599999999999998 -0.15000000000000002 0" quat="0.7071067811865475 0 -0.7071067811865475 0" />
    </body>
    <body name="evader" pos="3 0 0">
      <freejoint name="evader_free" />
      <inertial pos="0 0 0" mass="150" diaginertia="15 15 15" />
      <geom name="evader" type="sphere" size="0.5" rgba="0.7 0.3 0.8 1" contype="0" conaffinity="0" />
    </body>
  </worldbody>
  <actuator>
    <general name="thrust_6" site="thruster_6" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_8" site="thruster_8" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_9" site="thruster_9" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
