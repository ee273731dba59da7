<!-- 3-DoF arm of the AAC paper: a base yaw joint and two pitch joints, links 0.5 / 1.0 / 1.0 m.
     "paper" variant (these defaults): no gravity, near-massless links, joint armature 1 and
     damping 1, so each joint obeys th'' = u - th' independently (the authors' dynamics).
     aac_jax.envs.make("robot_arm", variant="physical") swaps in gravity and real link inertia. -->
<mujoco model="robot_arm">
  <option timestep="0.1" integrator="RK4" gravity="0 0 0">
    <flag contact="disable"/>
  </option>
  <default>
    <joint type="hinge" damping="1" armature="1"/>
    <geom type="capsule" size="0.03" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1"/>
    <body name="base">
      <joint name="yaw" axis="0 0 1"/>
      <inertial pos="0 0 0.25" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
      <geom name="base" fromto="0 0 0 0 0 0.5" rgba="0.3 0.3 0.3 1" mass="0"/>
      <body name="upper_arm" pos="0 0 0.5">
        <joint name="shoulder" axis="0 -1 0"/>
        <inertial pos="0.5 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
        <geom name="upper_arm" fromto="0 0 0 1 0 0" rgba="0.2 0.4 0.8 1" mass="0"/>
        <body name="forearm" pos="1 0 0">
          <joint name="elbow" axis="0 -1 0"/>
          <inertial pos="0.5 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
          <geom name="forearm" fromto="0 0 0 1 0 0" rgba="0.8 0.4 0.2 1" mass="0"/>
          <site name="end_effector" pos="1 0 0" size="0.04" rgba="1 0 0 1"/>
        </body>
      </body>
    </body>
    <site name="goal" pos="0.75 0.75 0.15" size="0.04" rgba="0 0.8 0 0.6"/>
    <site name="fake_goal" pos="0.75 0.75 0.15" size="0.03" rgba="1.0 0.5 0.0 0.7"/>
  </worldbody>
  <actuator>
    <motor name="yaw" joint="yaw" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
    <motor name="shoulder" joint="shoulder" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
    <motor name="elbow" joint="elbow" gear="1" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
