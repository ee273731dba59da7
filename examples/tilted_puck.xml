<!-- A puck on a tilted, sticky table: two slide joints with viscous friction, and gravity's
     component along the table as a constant pull.  examples/tilted_puck.py sets the tilt,
     friction, mass and force limit on the compiled model from its config. -->
<mujoco model="tilted_puck">
  <option timestep="0.05" integrator="RK4" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="table" type="plane" size="3 3 0.1" rgba="0.85 0.8 0.7 1" contype="0" conaffinity="0"/>
    <body name="puck" pos="0 0 0.05">
      <joint name="slide_x" type="slide" axis="1 0 0" damping="0.5"/>
      <joint name="slide_y" type="slide" axis="0 1 0" damping="0.5"/>
      <geom name="puck" type="cylinder" size="0.1 0.05" mass="0.4" rgba="0.7 0.2 0.2 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push_x" joint="slide_x" gear="2" ctrlrange="-1 1" ctrllimited="true"/>
    <motor name="push_y" joint="slide_y" gear="2" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
