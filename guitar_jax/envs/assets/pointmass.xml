<mujoco model="pointmass">
  <compiler angle="radian"/>
  <option timestep="0.05" gravity="0 0 0"/>
  <worldbody>
    <body name="mass" pos="0 0 0">
      <joint name="x" type="slide" axis="1 0 0" damping="1" limited="false"/>
      <joint name="y" type="slide" axis="0 1 0" damping="1" limited="false"/>
      <geom name="mass_geom" type="sphere" size="0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="x" gear="2" ctrllimited="true" ctrlrange="-1 1"/>
    <motor joint="y" gear="2" ctrllimited="true" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
