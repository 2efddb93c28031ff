<mujoco model="best-id-250">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="20" diaginertia="0.3 0.75 0.75" quat="0.7071067811865476 0 -0.7071067811865475 0" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="0 0 0.15" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_auxiliary" type="box" size="0.15 0.15 0.15" pos="0 0 -0.15" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
    </body>
    <body name="evader" pos="3 0 0">
      <freejoint name="evader_free" />
      <inertial pos="0 0 0" mass="150" diaginertia="15 15 15" />
      <geom name="evader" type="sphere" size="0.5" rgba="0.7 0.3 0.8 1" contype="0" conaffinity="0" />
    </body>
  </worldbody>
  <actuator>
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
