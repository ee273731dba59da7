"""Velocity control of a quadcopter (AAC paper), as a pure-functional JAX env (closed-form RK4 by default, MJX on request).

The rigid body is an MJX free body integrated at 1 ms; at every internal step
this module computes, from rlschool's ``QuadrotorSim`` model (docs/method.md,
the three environments), the motor dynamics, rotor thrust and torque, and quadratic force and
moment drag, and applies them as a body wrench.  The inner controller (attitude
P, rate P, vertical-speed P and the mixer) turns the policy's
``(vz, pitch, roll, yaw)`` setpoints into four motor voltages once per 0.05 s
control step; the voltages are held for the 50 internal steps, as
``QuadrotorSim.step(voltages, 0.05)`` holds them.

The mixer is implemented as docs/method.md states it, with ``(p, q, r)`` the rate-loop
outputs about body x, y, z.  With rlschool's rotor layout (1: +x+y, 2: -x+y,
3: -x-y, 4: +x-y) its ``p`` column is the roll pattern, its ``r`` column the pitch
pattern and its ``q`` column the diagonal (yaw-torque) pattern; so, as specified,
the pitch torque follows the yaw-rate loop and the (transient) yaw torque the
pitch-rate loop.  We keep the stated mixer rather than guess another.

Variants:

* ``paper``: the authors' constants (0.5 kg).  Two quirks of rlschool are kept
  and stated: its rigid body has no gyroscopic term (MuJoCo's ``w x I w`` is
  cancelled by an equal torque), and its "accelerometer" never sees the body's
  acceleration: it reads gravity rotated into the body frame only.
* ``px4_1400g``: the paper's real drone, 1.40 kg and 35 cm axle distance
  (rotors at +-0.124 m).  Assumed: inertia scaled from the paper variant by
  mass x arm length^2 (x1.32), rlschool's rotor, motor and drag constants, the
  collective offset set to the computed hover voltage, the gyroscopic term kept,
  and a true accelerometer (specific force: thrust and drag over mass).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import TYPE_CHECKING, Optional

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from aac_jax.advising.attitude import rotation_matrix
from aac_jax.errors import BadInput

from . import _mjx, rigid_body
from .base import GoalEnv, Rules
from .validation import COUNT, NONNEGATIVE, POSITIVE, validate

if TYPE_CHECKING:
    from mujoco import mjx

XML_PATH = os.path.join(os.path.dirname(__file__), "quadcopter.xml")
VARIANTS = ("paper", "px4_1400g")


@dataclasses.dataclass(frozen=True)
class QuadcopterConfig:
    """Constants of the quadcopter; the defaults are the authors' (rlschool's) ones."""

    variant: str = "paper"
    """paper (0.5 kg, rlschool) or px4_1400g (the paper's real 1.40 kg drone, assumed constants)."""
    dt: float = 0.05
    """Control step, in seconds."""
    internal_dt: float = 0.001
    """Physics step, in seconds (the control step must be a multiple)."""
    rigid_body: str = "closed_form"
    """closed_form: MuJoCo's semi-implicit Euler step of the free body written out (equal to
    mjx.step to float32 rounding, tested; about 15x fewer GPU kernels per internal step), or
    mjx: mjx.step itself."""
    mass: Optional[float] = None
    """Body mass in kg (None: 0.5 for paper, 1.40 for px4_1400g)."""
    inertia: Optional[tuple] = None
    """Diagonal inertia in kg m^2 (None: the variant's)."""
    force_drag: tuple = (0.12, 0.12, 0.10)
    """Quadratic force-drag coefficients (body axes)."""
    moment_drag: tuple = (0.074, 0.074, 0.0506)
    """Quadratic moment-drag coefficients (body axes)."""
    thrust_coeffs: tuple = (1.538e-5, -2.5e-4, 0.0)
    """CT0, CT1, CT2 of thrust = CT0 w^2 + CT1 w v + CT2 v^2 sign(v)."""
    motor_mm: float = 0.010
    """Motor load torque Mm."""
    motor_jm: float = 2.573e-4
    """Rotor inertia Jm."""
    motor_ra: float = 0.2010
    """Armature resistance RA."""
    motor_phi: float = 0.017242179827506
    """Motor constant phi."""
    arm_length: Optional[float] = None
    """Rotor offset along x and y from the centre, m (None: 0.18 paper, 0.35/2/sqrt(2) px4_1400g)."""
    voltage_limits: tuple = (0.1, 15.0)
    """Motor voltages are clipped to this range."""
    gravity: float = 9.8
    """Gravity along -z, m/s^2."""
    attitude_gains: tuple = (10.0, 10.0, 1.5)
    """P gains of the (roll, pitch, yaw) attitude loop."""
    rate_limits: tuple = (300.0 / 57.3, 300.0 / 57.3, 200.0 / 57.3)
    """Body-rate setpoint limits, rad/s."""
    rate_gains: tuple = (3.0, 3.0, 1.0)
    """P gains of the body-rate loop."""
    vz_gain: float = 3.0
    """Gain of the collective on the vertical-speed error."""
    hover_voltage: Optional[float] = None
    """Collective offset, V (None: 5.0 for paper, the computed hover voltage for px4_1400g)."""
    mixer_arm: float = 0.2
    """l of the mixer T1 = c + l(p+q-r), T2 = c + l(p-q+r), T3 = c - l(p-q-r), T4 = c - l(p+q+r)."""
    vz_limit: float = 2.0
    """Actions in [-1, 1] map to vz setpoints in [-vz_limit, vz_limit] m/s."""
    angle_limit: float = 0.2
    """... and to pitch, roll, yaw setpoints in [-angle_limit, angle_limit] rad."""
    init_velocity_range: float = 2.0
    """Each initial world-velocity component is +-U(0, r)."""
    init_rate_range: float = 5.0
    """Each initial body rate is +-U(0, r)."""
    goal_range: float = 1.0
    """Goal velocities ~ U(-r, r)^3."""
    success_velocity: float = 0.05
    """Success when the velocity error is below this."""
    max_steps: int = 1000
    """Episodes truncate after this many control steps."""
    success_bonus: float = 50.0
    """Reward added on success."""
    num_eval_episodes: int = 10
    """Size of the fixed evaluation set, drawn once from the env's own distribution."""
    eval_seed: int = 2025
    """Seed of that draw."""


DEFAULT_CONFIG = QuadcopterConfig()
RANGES = {
    **dict.fromkeys(
        ("dt", "internal_dt", "mass", "inertia", "motor_jm", "motor_ra", "motor_phi", "arm_length", "gravity",
         "rate_limits", "hover_voltage", "mixer_arm", "vz_limit", "angle_limit", "success_velocity", "goal_range"),
        POSITIVE,
    ),
    **dict.fromkeys(
        ("force_drag", "moment_drag", "motor_mm", "voltage_limits", "attitude_gains", "rate_gains", "vz_gain",
         "init_velocity_range", "init_rate_range", "success_bonus"),
        NONNEGATIVE,
    ),
    **dict.fromkeys(("max_steps", "num_eval_episodes"), COUNT),
}  # fmt: skip


@dataclasses.dataclass(frozen=True)
class QuadConstants:
    """Variant-resolved constants (derived from the config, never written back to it)."""

    mass: float
    inertia: tuple
    arm_length: float
    hover_voltage: float
    cancel_gyroscopic: bool
    true_accelerometer: bool


def hover_voltage(config: QuadcopterConfig, mass: float) -> float:
    """Voltage at which four rotors in steady state carry ``mass`` (me = Mm at steady state)."""
    thrust = mass * config.gravity / 4.0
    speed = math.sqrt(thrust / config.thrust_coeffs[0])
    return config.motor_phi * speed + config.motor_mm * config.motor_ra / config.motor_phi


def resolve(config: QuadcopterConfig) -> QuadConstants:
    if config.variant not in VARIANTS:
        raise BadInput(f"unknown quadcopter variant {config.variant!r}; valid variants: {', '.join(VARIANTS)}")
    if config.rigid_body not in ("closed_form", "mjx"):
        raise BadInput(f"rigid_body must be 'closed_form' or 'mjx', not {config.rigid_body!r}")
    paper = config.variant == "paper"
    mass = config.mass if config.mass is not None else (0.5 if paper else 1.40)
    arm = config.arm_length if config.arm_length is not None else (0.18 if paper else 0.35 / 2 / math.sqrt(2))
    if config.inertia is not None:
        inertia = tuple(config.inertia)
    else:
        base = (0.0135, 0.0135, 0.024)
        scale = 1.0 if paper else (1.40 / 0.5) * (arm / 0.18) ** 2
        inertia = tuple(i * scale for i in base)
    hover = (
        config.hover_voltage if config.hover_voltage is not None else (5.0 if paper else hover_voltage(config, mass))
    )
    return QuadConstants(mass, inertia, arm, hover, cancel_gyroscopic=paper, true_accelerometer=not paper)


@struct.dataclass
class QuadPhysics:
    """The quadcopter's physics state."""

    data: mjx.Data
    """The MJX rigid body (free joint: world position, quaternion, world velocity, body rates)."""
    rotor_speed: jax.Array
    """(4,) propeller angular speeds, rad/s."""
    specific_force: jax.Array
    """(3,) thrust plus drag over mass in the body frame, at the last internal step."""


def compute_reward(achieved_goal, desired_goal, action, observation, config=DEFAULT_CONFIG):
    """``-|v - g| dt + bonus*success``."""
    error = jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)
    return -error * config.dt + config.success_bonus * is_success(achieved_goal, desired_goal, config).astype(
        jnp.float32
    )


def is_success(achieved_goal, desired_goal, config=DEFAULT_CONFIG):
    """World velocity within success_velocity of the goal."""
    return jnp.linalg.norm(achieved_goal - desired_goal, axis=-1) < config.success_velocity


def is_failure(observation, config=DEFAULT_CONFIG):
    """The quadcopter task has no failure rule."""
    return jnp.zeros(jnp.shape(observation)[:-1], bool)


class Quadcopter(GoalEnv):
    """Track a 3-D world-velocity goal with (vz, pitch, roll, yaw) setpoints."""

    config_ranges = RANGES
    config_choices = {"variant": VARIANTS, "rigid_body": ("closed_form", "mjx")}

    name = "quadcopter"
    rules = Rules(compute_reward, is_success, is_failure)
    variants = VARIANTS
    observation_size = 12
    goal_size = 3
    action_size = 4

    def __init__(self, config: QuadcopterConfig = DEFAULT_CONFIG):
        if config.variant not in VARIANTS:
            raise BadInput(f"unknown quadcopter variant {config.variant!r}; valid variants: {', '.join(VARIANTS)}")
        validate(self.name, config, self.config_ranges, self.config_choices)
        if config.voltage_limits[0] >= config.voltage_limits[1]:
            raise BadInput(
                f"quadcopter: voltage_limits must be (low, high) with low < high, got {config.voltage_limits}"
            )
        self.config = config
        self.constants = resolve(config)
        self.dt = float(config.dt)
        self.max_steps = int(config.max_steps)
        self.substeps = int(round(config.dt / config.internal_dt))
        if self.substeps < 1 or abs(self.substeps * config.internal_dt - config.dt) > 1e-9:
            raise BadInput(f"dt ({config.dt}) must be a positive multiple of internal_dt ({config.internal_dt})")
        self.num_eval_episodes = int(config.num_eval_episodes)
        a = self.constants.arm_length
        self.rotors = np.array([[a, a, 0.0], [-a, a, 0.0], [-a, -a, 0.0], [a, -a, 0.0]], np.float32)
        self.mj_model = self._build_model()
        with jax.ensure_compile_time_eval():
            # on this process's device: mjx defaults to jax.devices()[0], another host's in a multi-host run
            self.mjx_model = _mjx.load().put_model(self.mj_model, device=jax.local_devices()[0])
            keys = jax.random.split(jax.random.PRNGKey(config.eval_seed), self.num_eval_episodes)
            v, w, goal = jax.vmap(self._sample)(keys)
        self._eval = tuple(np.asarray(x) for x in (v, w, goal))

    def _build_model(self) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_file(XML_PATH)
        spec.option.timestep = self.config.internal_dt
        spec.option.gravity = [0, 0, -self.config.gravity]
        body = spec.body("quad")
        body.mass = self.constants.mass
        body.inertia = list(self.constants.inertia)
        a = self.constants.arm_length
        for i, (x, y, _) in enumerate(self.rotors, start=1):
            spec.geom(f"rotor{i}").pos = [float(x), float(y), 0.02]
        spec.geom("frame_a").fromto = [-a, -a, 0, a, a, 0]
        spec.geom("frame_b").fromto = [-a, a, 0, a, -a, 0]
        return spec.compile()

    @property
    def eval_goals(self) -> np.ndarray:
        return self._eval[2].copy()

    # the model of rlschool's QuadrotorSim: motors, thrust, drag, as a world wrench on the body
    def _forces(self, qpos, qvel, rotor_speed, voltage):
        """(new rotor speeds, world wrench at the centre of mass, body specific force), all as
        tuples of scalars (4, 6 and 3 of them), from tuples of qpos, qvel, speeds and volts."""
        c, k = self.config, self.constants
        r = rigid_body.rotation_entries(*qpos[3:7])
        v_world, w_body = qvel[:3], qvel[3:6]
        low, high = c.voltage_limits
        motor_torque, speed = [], []
        for i in range(4):
            volts = jnp.clip(voltage[i], low, high)
            motor_torque.append(c.motor_phi / c.motor_ra * (volts - c.motor_phi * rotor_speed[i]))
            speed.append(rotor_speed[i] + c.internal_dt * (motor_torque[i] - c.motor_mm) / c.motor_jm)
        body_v = rigid_body.apply_transpose(r, v_world)
        ct0, ct1, ct2 = c.thrust_coeffs
        thrust, torque = [], [0.0, 0.0, 0.0]
        for i, (rx, ry, _) in enumerate(self.rotors.tolist()):
            lever = math.hypot(rx, ry)
            v_axial = body_v[2] + (w_body[0] * ry - w_body[1] * rx) * lever
            sign = jnp.where(v_axial > 0, 1.0, -1.0)
            t = ct0 * speed[i] * speed[i] + ct1 * speed[i] * v_axial + ct2 * v_axial * v_axial * sign
            thrust.append(t)
            torque[0] = torque[0] + ry * t
            torque[1] = torque[1] - rx * t
        torque[2] = -motor_torque[0] + motor_torque[1] - motor_torque[2] + motor_torque[3]
        speed_norm, rate_norm = rigid_body.norm(v_world), rigid_body.norm(w_body)
        force_body = tuple(-speed_norm * c.force_drag[i] * body_v[i] for i in range(3))
        force_body = (force_body[0], force_body[1], force_body[2] + sum(thrust))
        torque_body = tuple(torque[i] - rate_norm * c.moment_drag[i] * w_body[i] for i in range(3))
        if k.cancel_gyroscopic:
            gyroscopic = rigid_body.cross(w_body, tuple(k.inertia[i] * w_body[i] for i in range(3)))
            torque_body = tuple(torque_body[i] + gyroscopic[i] for i in range(3))
        wrench = rigid_body.apply(r, force_body) + rigid_body.apply(r, torque_body)
        return tuple(speed), wrench, tuple(f / k.mass for f in force_body)

    def _closed_form_step(self, carry, voltage):
        qpos, qvel, rotor_speed, _ = carry
        speed, wrench, specific_force = self._forces(qpos, qvel, rotor_speed, voltage)
        qpos, qvel = rigid_body.free_body_euler(
            qpos,
            qvel,
            wrench,
            self.constants.mass,
            self.constants.inertia,
            self.config.gravity,
            self.config.internal_dt,
        )
        return qpos, qvel, speed, specific_force

    def run_voltages(self, phys: QuadPhysics, voltage) -> QuadPhysics:
        """Hold ``voltage`` for one control step of internal steps."""
        return self._run(phys, voltage, self.substeps)

    def _run(self, phys: QuadPhysics, voltage, steps: int) -> QuadPhysics:
        data = phys.data
        volts = tuple(voltage[i] for i in range(4))
        if self.config.rigid_body == "mjx":

            def mjx_body(p, _):
                d = p.data
                speed, wrench, specific_force = self._forces(
                    tuple(d.qpos[i] for i in range(7)),
                    tuple(d.qvel[i] for i in range(6)),
                    tuple(p.rotor_speed[i] for i in range(4)),
                    volts,
                )
                d = _mjx.load().step(
                    self.mjx_model, d.replace(xfrc_applied=d.xfrc_applied.at[1].set(jnp.stack(wrench)))
                )
                return QuadPhysics(data=d, rotor_speed=jnp.stack(speed), specific_force=jnp.stack(specific_force)), None

            phys, _ = jax.lax.scan(mjx_body, phys, None, length=steps)
            return phys

        # only the scalars that change ride the loop, not the whole mjx.Data
        def light_body(carry, _):
            return self._closed_form_step(carry, volts), None

        carry = tuple(
            tuple(x[i] for i in range(x.shape[0]))
            for x in (data.qpos, data.qvel, phys.rotor_speed, phys.specific_force)
        )
        (qpos, qvel, speed, specific_force), _ = jax.lax.scan(light_body, carry, None, length=steps)
        data = data.replace(
            qpos=jnp.stack(qpos), qvel=jnp.stack(qvel), time=data.time + steps * self.config.internal_dt
        )
        return QuadPhysics(data=data, rotor_speed=jnp.stack(speed), specific_force=jnp.stack(specific_force))

    def controller(self, phys: QuadPhysics, action):
        """Motor voltages from the policy's action in [-1, 1] (attitude P, rate P, vz P, mixer)."""
        c = self.config
        a = jnp.clip(action, -1.0, 1.0)
        return self.attitude_controller(
            phys,
            c.angle_limit * a[1],
            c.angle_limit * a[2],
            c.angle_limit * a[3],
            self.collective(phys, c.vz_limit * a[0]),
        )

    def collective(self, phys: QuadPhysics, vz_setpoint):
        """The collective voltage of the vertical-speed P law, ``vz_gain (vz_sp - body vz) + hover``."""
        body_vz = (rotation_matrix(phys.data.qpos[3:7]).T @ phys.data.qvel[:3])[2]
        return self.config.vz_gain * (vz_setpoint - body_vz) + self.constants.hover_voltage

    def attitude_controller(
        self, phys: QuadPhysics, pitch_sp, roll_sp, yaw_sp, collective, standard_mixer: bool = False
    ):
        """Motor voltages that steer to an attitude (sim frame, rad) at a collective voltage:
        attitude P, rate P and the mixer. The deploy vehicle drives it with MAVLink setpoints.

        ``standard_mixer`` (static) swaps the stated mixer (module docstring) for the X mixer
        whose columns are the roll, pitch and yaw torque patterns of these rotors, as PX4's
        own attitude control has; the policy was trained with the stated one.
        """
        c = self.config
        pitch, roll, yaw = rigid_body.attitude(rotation_matrix(phys.data.qpos[3:7]))
        yaw_error = jnp.mod(yaw_sp - yaw + jnp.pi, 2 * jnp.pi) - jnp.pi
        errors = jnp.stack([roll_sp - roll, pitch_sp - pitch, yaw_error])
        limits = jnp.asarray(c.rate_limits)
        rate_sp = jnp.clip(jnp.asarray(c.attitude_gains) * errors, -limits, limits)
        p, q, r = jnp.asarray(c.rate_gains) * (rate_sp - phys.data.qvel[3:6])
        l = c.mixer_arm  # noqa: E741
        if standard_mixer:  # rotors 1: +x+y, 2: -x+y, 3: -x-y, 4: +x-y; yaw from the motor torques
            volts = jnp.stack(
                [
                    collective + l * (p - q - r),
                    collective + l * (p + q + r),
                    collective + l * (-p + q - r),
                    collective + l * (-p - q + r),
                ]
            )
        else:
            volts = jnp.stack(
                [
                    collective + l * (p + q - r),
                    collective + l * (p - q + r),
                    collective - l * (p - q - r),
                    collective - l * (p + q + r),
                ]
            )
        return jnp.clip(volts, *c.voltage_limits)

    def run_internal(self, phys: QuadPhysics, voltage, steps: int) -> QuadPhysics:
        """Hold ``voltage`` for ``steps`` internal steps (``steps`` static)."""
        return self._run(phys, voltage, steps)

    def physics_at_rest(self) -> QuadPhysics:
        """Level, still, rotors stopped, at the origin: a vehicle on the pad."""
        return self._physics(jnp.zeros((3,)), jnp.zeros((3,)))

    def physics_in_hover(self) -> QuadPhysics:
        """Level, still, each rotor at the speed whose thrust carries a quarter of the weight:
        where an OFFBOARD flight starts after a takeoff."""
        phys = self.physics_at_rest()
        speed = math.sqrt(self.constants.mass * self.config.gravity / 4.0 / self.config.thrust_coeffs[0])
        return phys.replace(rotor_speed=jnp.full((4,), speed, jnp.float32))

    def start_episode(self, phys: QuadPhysics, goal, adviser=None):
        """An episode State from a given physics state and goal (adviser memory zeroed)."""
        return self._start(phys, jnp.asarray(goal, jnp.float32), adviser)

    # GoalEnv hooks
    def _sample(self, key):
        c = self.config
        k_v, k_vs, k_w, k_ws, k_g = jax.random.split(key, 5)

        def signed(k_mag, k_sign, scale):
            sign = jnp.where(jax.random.uniform(k_sign, (3,)) > 0.5, 1.0, -1.0)
            return scale * jax.random.uniform(k_mag, (3,)) * sign

        velocity = signed(k_v, k_vs, c.init_velocity_range)
        rates = signed(k_w, k_ws, c.init_rate_range)
        goal = jax.random.uniform(k_g, (3,), minval=-c.goal_range, maxval=c.goal_range)
        return velocity, rates, goal

    def _physics(self, velocity, rates) -> QuadPhysics:
        data = _mjx.load().make_data(self.mjx_model)
        qvel = jnp.concatenate([velocity, rates]).astype(jnp.float32)
        return QuadPhysics(
            data=data.replace(qvel=qvel),
            rotor_speed=jnp.zeros((4,), jnp.float32),
            specific_force=jnp.zeros((3,), jnp.float32),
        )

    def _sample_initial(self, key):
        velocity, rates, goal = self._sample(key)
        return self._physics(velocity, rates), goal

    def _eval_initial(self, index):
        v, w, g = (jnp.asarray(x)[index] for x in self._eval)
        return self._physics(v, w), g

    def _physics_step(self, phys, action):
        return self.run_voltages(phys, self.controller(phys, action))

    def _observe(self, phys: QuadPhysics):
        rotation = rotation_matrix(phys.data.qpos[3:7])
        v_world = phys.data.qvel[:3]
        body_v = rotation.T @ v_world
        if self.constants.true_accelerometer:
            accelerometer = phys.specific_force
        else:  # rlschool's reading: gravity rotated into the body frame, never the body's acceleration
            accelerometer = rotation.T @ jnp.array([0.0, 0.0, -self.config.gravity])
        pitch, roll, yaw = rigid_body.attitude(rotation)
        observation = jnp.concatenate([body_v, accelerometer, phys.data.qvel[3:6], jnp.stack([pitch, roll, yaw])])
        return observation.astype(jnp.float32), v_world.astype(jnp.float32)
