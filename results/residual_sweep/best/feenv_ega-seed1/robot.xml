<mujoco model="best-id-693">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="70" diaginertia="4.015481497173365 4.678691900947189 6.284398030450875" quat="0.6273332082227633 -0.5627661259420901 -0.5356909215055482 -0.05275007080188041" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="0 0.12857142857142856 -0.2571428571428572" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_energy" type="box" size="0.15 0.15 0.15" pos="0 0.12857142857142856 0.042857142857142816" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_2_propulsion" type="box" size="0.15 0.15 0.15" pos="0.3 0.12857142857142856 0.042857142857142816" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_3_auxiliary" type="box" size="0.15 0.15 0.15" pos="0 0.12857142857142856 0.3428571428571428" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
      <geom name="module_4_energy" type="box" size="0.15 0.15 0.15" pos="0 -0.17142857142857143 0.042857142857142816" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_5_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.3 -0.17142857142857143 0.042857142857142816" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_6_energy" type="box" size="0.15 0.15 0.15" pos="0 -0.17142857142857143 -0.2571428571428572" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <site name="thruster_2" size="0.015" pos="0.44999999999999996 0.12857142857142856 0.042857142857142816" quat="0.7071067811865475 0 0.7071067811865475 0" />
      <site name="thruster_5" size="0.015" pos="-0.44999999999999996 -0.17142857142857143 0.042857142857142816" quat="0.7071067811865475 0 -0.7071067811865475 0" />
    </body>
    <body name="evader" pos="3 0 0">
      <freejoint name="evader_free" />
      <inertial pos="0 0 0" mass="150" diaginertia="15 15 15" />
      <geom name="evader" type="sphere" size="0.5" rgba="0.7 0.3 0.8 1" contype="0" conaffinity="0" />
    </body>
  </worldbody>
  <actuator>
    <general name="thrust_2" site="thruster_2" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_5" site="thruster_5" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
