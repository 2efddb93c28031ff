<mujoco model="best-id-564">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="90" diaginertia="6.749999999999996 13.949999999999998 19.349999999999998" quat="0 0.7071067811865475 0.7071067811865476 0" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="0.30000000000000004 -0.09999999999999999 0" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_connector" type="box" size="0.15 0.15 0.15" pos="5.551115123125783e-17 -0.09999999999999999 0" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0" />
      <geom name="module_2_energy" type="box" size="0.15 0.15 0.15" pos="0.30000000000000004 0.2 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_3_propulsion" type="box" size="0.15 0.15 0.15" pos="0.30000000000000004 0.5 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_4_energy" type="box" size="0.15 0.15 0.15" pos="5.551115123125783e-17 -0.39999999999999997 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_5_propulsion" type="box" size="0.15 0.15 0.15" pos="5.551115123125783e-17 -0.7 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_6_auxiliary" type="box" size="0.15 0.15 0.15" pos="-0.29999999999999993 -0.09999999999999999 0" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
      <geom name="module_7_energy" type="box" size="0.15 0.15 0.15" pos="-0.29999999999999993 0.2 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_8_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.29999999999999993 0.5 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <site name="thruster_3" size="0.015" pos="0.30000000000000004 0.65 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
      <site name="thruster_5" size="0.015" pos="5.551115123125783e-17 -0.85 0" quat="0.7071067811865475 0.7071067811865475 0 0" />
      <site name="thruster_8" size="0.015" pos="-0.29999999999999993 0.65 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
    </body>
    <body name="evader" pos="3 0 0">
      <freejoint name="evader_free" />
      <inertial pos="0 0 0" mass="150" diaginertia="15 15 15" />
      <geom name="evader" type="sphere" size="0.5" rgba="0.7 0.3 0.8 1" contype="0" conaffinity="0" />
    </body>
  </worldbody>
  <actuator>
    <general name="thrust_3" site="thruster_3" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_5" site="thruster_5" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_8" site="thruster_8" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
