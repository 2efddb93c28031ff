<mujoco model="best-id-711">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="80" diaginertia="10.199999999999998 6.15 15.149999999999997" quat="0.7071067811865476 0 0 0.7071067811865475" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="-0.3 0.075 0" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_auxiliary" type="box" size="0.15 0.15 0.15" pos="-0.6 0.075 0" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
      <geom name="module_2_energy" type="box" size="0.15 0.15 0.15" pos="0 0.075 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_3_energy" type="box" size="0.15 0.15 0.15" pos="0.3 0.075 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_4_propulsion" type="box" size="0.15 0.15 0.15" pos="0.5999999999999999 0.075 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_5_propulsion" type="box" size="0.15 0.15 0.15" pos="0 0.375 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_6_energy" type="box" size="0.15 0.15 0.15" pos="0 -0.22499999999999998 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_7_propulsion" type="box" size="0.15 0.15 0.15" pos="0 -0.525 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <site name="thruster_4" size="0.015" pos="0.7499999999999998 0.075 0" quat="0.7071067811865475 0 0.7071067811865475 0" />
      <site name="thruster_5" size="0.015" pos="0 0.5249999999999999 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
      <site name="thruster_7" size="0.015" pos="0 -0.675 0" quat="0.7071067811865475 0.7071067811865475 0 0" />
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
    <general name="thrust_7" site="thruster_7" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
