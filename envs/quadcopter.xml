<!-- Quadcopter of the AAC paper (velocity control): one free-floating rigid body.
     Rotor thrust, motor dynamics and drag are applied as body wrenches by envs/quadcopter.py
     at every 1 ms internal step; MuJoCo integrates the rigid body (Euler, z up, gravity -z).
     Mass and inertia below are the "paper" variant (rlschool's QuadrotorSim constants). -->
<mujoco model="quadcopter">
  <option timestep="0.001" integrator="Euler" gravity="0 0 -9.8">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="20 20 0.1" pos="0 0 -5" rgba="0.9 0.9 0.9 1"/>
    <body name="quad" pos="0 0 0">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.0135 0.0135 0.024"/>
      <geom name="frame_a" type="capsule" fromto="-0.18 -0.18 0 0.18 0.18 0" size="0.015" mass="0" rgba="0.2 0.2 0.2 1"/>
      <geom name="frame_b" type="capsule" fromto="-0.18 0.18 0 0.18 -0.18 0" size="0.015" mass="0" rgba="0.2 0.2 0.2 1"/>
      <geom name="rotor1" type="cylinder" pos="0.18 0.18 0.02" size="0.1 0.005" mass="0" rgba="0.8 0.2 0.2 0.5"/>
      <geom name="rotor2" type="cylinder" pos="-0.18 0.18 0.02" size="0.1 0.005" mass="0" rgba="0.2 0.2 0.8 0.5"/>
      <geom name="rotor3" type="cylinder" pos="-0.18 -0.18 0.02" size="0.1 0.005" mass="0" rgba="0.2 0.2 0.8 0.5"/>
      <geom name="rotor4" type="cylinder" pos="0.18 -0.18 0.02" size="0.1 0.005" mass="0" rgba="0.8 0.2 0.2 0.5"/>
    </body>
  </worldbody>
</mujoco>
