<mujoco model="best-id-205">
  <compiler angle="radian" inertiafromgeom="false" alignfree="false" />
  <option timestep="0.5" gravity="0 0 0" integrator="Euler">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="robot" pos="0 0 0">
      <freejoint name="robot_free" />
      <inertial pos="0 0 0" mass="70" diaginertia="3.0885227565263733 11.097191529187914 13.135714285714284" quat="0 -0.5649762279253906 0.8251071820552751 0" />
      <geom name="module_0_control" type="box" size="0.15 0.15 0.15" pos="0.21428571428571427 0 0" rgba="0.15 0.35 0.85 1" contype="0" conaffinity="0" />
      <geom name="module_1_connector" type="box" size="0.15 0.15 0.15" pos="-0.08571428571428572 0 0" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0" />
      <geom name="module_2_energy" type="box" size="0.15 0.15 0.15" pos="-0.08571428571428572 -0.3 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_3_energy" type="box" size="0.15 0.15 0.15" pos="0.21428571428571427 0.3 0" rgba="0.95 0.8 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_4_propulsion" type="box" size="0.15 0.15 0.15" pos="0.21428571428571427 0.6 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <geom name="module_5_auxiliary" type="box" size="0.15 0.15 0.15" pos="-0.3857142857142857 0 0" rgba="0.2 0.7 0.3 1" contype="0" conaffinity="0" />
      <geom name="module_6_propulsion" type="box" size="0.15 0.15 0.15" pos="-0.08571428571428572 -0.6 0" rgba="0.85 0.2 0.15 1" contype="0" conaffinity="0" />
      <site name="thruster_4" size="0.015" pos="0.21428571428571427 0.75 0" quat="0.7071067811865475 -0.7071067811865475 0 0" />
      <site name="thruster_6" size="0.015" pos="-0.08571428571428572 -0.75 0" quat="0.7071067811865475 0.7071067811865475 0 0" />
    </body>
    <body name="evader" pos="3 0 0">
      <freejoint name="evader_free" />
      <inertial pos="0 0 0" mass="150" diaginertia="15 15 15" />
      <geom name="evader" type="sphere" size="0.5" rgba="0.7 0.3 0.8 1" contype="0" conaffinity="0" />
    </body>
  </worldbody>
  <actuator>
    <general name="thrust_4" site="thruster_4" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="thrust_6" site="thruster_6" gear="0 0 -1 0 0 0" gainprm="50" ctrllimited="true" ctrlrange="0 1" />
    <general name="wheel_x" joint="robot_free" gear="0 0 0 1 0 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_y" joint="robot_free" gear="0 0 0 0 1 0" ctrllimited="true" ctrlrange="-1 1" />
    <general name="wheel_z" joint="robot_free" gear="0 0 0 0 0 1" ctrllimited="true" ctrlrange="-1 1" />
  </actuator>
</mujoco>
