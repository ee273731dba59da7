<!-- 2-D mass-spring-damper of the AAC paper: m x'' = f - c x' - k x per axis.
     The constants below are the defaults; aac_jax.envs.make() overrides them
     on the compiled model from MassSpringDamperConfig. -->
<mujoco model="mass_spring_damper">
  <option timestep="0.05" integrator="RK4" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="6 6 0.1" rgba="0.9 0.9 0.9 1" contype="0" conaffinity="0"/>
    <site name="goal" pos="0 0 0.1" size="0.06" rgba="0.1 0.7 0.1 0.7"/>
    <site name="fake_goal" pos="0 0 0.1" size="0.05" rgba="1.0 0.5 0.0 0.7"/>
    <body name="mass" pos="0 0 0.1">
      <joint name="slide_x" type="slide" axis="1 0 0" stiffness="0.25" damping="0.25"/>
      <joint name="slide_y" type="slide" axis="0 1 0" stiffness="0.25" damping="0.25"/>
      <geom name="mass" type="sphere" size="0.1" mass="0.5" rgba="0.2 0.4 0.8 1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="force_x" joint="slide_x" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
    <motor name="force_y" joint="slide_y" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
