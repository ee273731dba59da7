"""The 3-DoF robot arm of the AAC paper, as a pure-functional JAX env (closed-form RK4 by default, MJX on request).

Variants:

* ``paper`` (default): the authors' dynamics, ``th'' = u - th'`` per joint,
  independent joints, no gravity.  Realised in MJX with near-massless links and
  joint armature 1 plus damping 1, so the joint-space mass matrix is the identity.
* ``physical``: gravity (9.81 m/s^2) and real link inertia.  Assumed constants:
  0.3 kg per moving link spread along the link (0.5 kg base), armature 0.05,
  damping 0.1 N m s, and a torque limit of 5 N m (gear 5), enough to hold the
  arm out horizontally (about 3 N m at the shoulder).  Its light joints are stiff
  for one RK4 step of 0.1 s (random torques drove the state to NaN), so each
  control step is PHYSICAL_SUBSTEPS RK4 steps of dt / PHYSICAL_SUBSTEPS.

Physics (``RobotArmConfig.physics``): ``closed_form`` (default) integrates the paper
variant's per-joint equation ``armature th'' = gear u - damping th'`` (the MJCF model's
own constants; its links' 1e-6 kg are left out) with RK4 written out so that it fuses;
``mjx`` calls ``mjx.step``.  The two agree to float32 rounding (tested).  The physical
variant, whose mass matrix depends on the pose, always steps with ``mjx.step``.

Observation ``(cos th, sin th, th')`` (9), achieved goal = end-effector position
from the forward kinematics of docs/method.md, the three environments, goal x, y ~ U(0.5, 1),
z ~ U(0, 0.3).
"""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from aac_jax.errors import BadInput

from . import mjx_backend
from .base import GoalEnv, Rules
from .joints import PHYSICS, JointState, mjx_step, rk4
from .validation import COUNT, NONNEGATIVE, POSITIVE, validate

XML_PATH = os.path.join(os.path.dirname(__file__), "robot_arm.xml")
VARIANTS = ("paper", "physical")
PHYSICAL_SUBSTEPS = 10


@dataclasses.dataclass(frozen=True)
class RobotArmConfig:
    """Constants of the 3-DoF arm; the defaults are the authors'."""

    variant: str = "paper"
    """paper (independent joints, th'' = u - th') or physical (gravity and link inertia)."""
    dt: float = 0.1
    """Control step and RK4 step, in seconds."""
    physics: str = "closed_form"
    """closed_form (paper variant: the joints' equation, RK4 written out), mjx (mjx.step) or mjx-warp
    (mjx.step on MuJoCo Warp: a CUDA GPU with warp-lang); physical uses mjx unless mjx-warp is asked."""
    link_lengths: tuple = (0.5, 1.0, 1.0)
    """l1 (base height), l2, l3 in metres."""
    goal_low: tuple = (0.5, 0.5, 0.0)
    """Lower corner of the goal box."""
    goal_high: tuple = (1.0, 1.0, 0.3)
    """Upper corner of the goal box."""
    init_angle_range: float = float(np.pi)
    """Initial joint angles ~ U(-r, r)."""
    init_velocity_range: float = 0.005
    """Initial joint velocities ~ U(-r, r)."""
    success_distance: float = 0.01
    """Success when the end effector is closer than this to the goal."""
    failure_velocity: float = 3.0
    """Failure when any |th'| exceeds this."""
    max_steps: int = 1000
    """Episodes truncate (not terminate) after this many steps."""
    distance_weight: float = 1.0
    """Weight of the distance in the step reward."""
    velocity_weight: float = 0.1
    """Weight of the joint-velocity norm in the step reward."""
    action_weight: float = 0.1
    """Weight of the action norm in the step reward."""
    success_bonus: float = 50.0
    """Reward added on success."""
    failure_penalty: float = 50.0
    """Reward subtracted on failure."""
    num_eval_episodes: int = 10
    """Size of the fixed evaluation set, drawn once from the env's own distribution."""
    eval_seed: int = 2025
    """Seed of that draw (the set is the same on every machine)."""


DEFAULT_CONFIG = RobotArmConfig()
RANGES = {
    **dict.fromkeys(("dt", "link_lengths", "success_distance", "failure_velocity"), POSITIVE),
    **dict.fromkeys(
        (
            "init_angle_range",
            "init_velocity_range",
            "distance_weight",
            "velocity_weight",
            "action_weight",
            "success_bonus",
            "failure_penalty",
        ),
        NONNEGATIVE,
    ),
    **dict.fromkeys(("max_steps", "num_eval_episodes"), COUNT),
}


def forward_kinematics(angles, link_lengths=DEFAULT_CONFIG.link_lengths):
    """End-effector (x, y, z) of joint angles (..., 3)."""
    l1, l2, l3 = link_lengths
    th1, th2, th3 = angles[..., 0], angles[..., 1], angles[..., 2]
    r = l2 * jnp.cos(th2) + l3 * jnp.cos(th2 + th3)
    return jnp.stack([r * jnp.cos(th1), r * jnp.sin(th1), l1 + l2 * jnp.sin(th2) + l3 * jnp.sin(th2 + th3)], -1)


def _joint_velocity(observation):
    return observation[..., 6:9]


def compute_reward(achieved_goal, desired_goal, action, observation, config=DEFAULT_CONFIG):
    """``(-w_d d - w_v |th'| - w_a |a|) dt + bonus*success - penalty*failure``."""
    distance = jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)
    shaped = (
        -config.distance_weight * distance
        - config.velocity_weight * jnp.linalg.norm(_joint_velocity(observation), axis=-1)
        - config.action_weight * jnp.linalg.norm(action, axis=-1)
    ) * config.dt
    success = is_success(achieved_goal, desired_goal, config).astype(jnp.float32)
    failure = is_failure(observation, config).astype(jnp.float32)
    return shaped + config.success_bonus * success - config.failure_penalty * failure


def is_success(achieved_goal, desired_goal, config=DEFAULT_CONFIG):
    """End effector within success_distance of the goal."""
    return jnp.linalg.norm(achieved_goal - desired_goal, axis=-1) < config.success_distance


def is_failure(observation, config=DEFAULT_CONFIG):
    """Any joint faster than failure_velocity."""
    return jnp.any(jnp.abs(_joint_velocity(observation)) > config.failure_velocity, axis=-1)


class RobotArm(GoalEnv):
    """Reach a 3-D goal with the end effector of a 3-DoF arm."""

    config_ranges = RANGES
    config_choices = {"physics": PHYSICS, "variant": VARIANTS}

    name = "robot_arm"
    rules = Rules(compute_reward, is_success, is_failure)
    variants = VARIANTS
    observation_size = 9
    goal_size = 3
    action_size = 3

    def __init__(self, config: RobotArmConfig = DEFAULT_CONFIG):
        if config.variant not in VARIANTS:
            raise BadInput(f"unknown robot_arm variant {config.variant!r}; valid variants: {', '.join(VARIANTS)}")
        validate(self.name, config, self.config_ranges, self.config_choices)
        if any(lo > hi for lo, hi in zip(config.goal_low, config.goal_high)):
            raise BadInput(
                f"robot_arm: goal_low must be <= goal_high in every axis, got {config.goal_low} and {config.goal_high}"
            )
        self.config = config
        self.dt = float(config.dt)
        self.physics = config.physics if config.physics != "closed_form" or config.variant != "physical" else "mjx"
        mjx_backend.require(self.physics, self.name)
        self.substeps = PHYSICAL_SUBSTEPS if config.variant == "physical" else 1
        self.max_steps = int(config.max_steps)
        self.num_eval_episodes = int(config.num_eval_episodes)
        self.mj_model = self._build_model()
        with jax.ensure_compile_time_eval():
            if self.physics != "closed_form":  # the closed form needs no MJX model (nor MJX's slow import)
                self.mjx_model, self._warp_data = mjx_backend.put_model(self.mj_model, self.physics)
            keys = jax.random.split(jax.random.PRNGKey(config.eval_seed), self.num_eval_episodes)
            qpos, qvel, goal = jax.vmap(self._sample)(keys)
        self._eval_qpos, self._eval_qvel, self._eval_goal = (np.asarray(x) for x in (qpos, qvel, goal))

    def _build_model(self) -> mujoco.MjModel:
        c = self.config
        spec = mujoco.MjSpec.from_file(XML_PATH)
        spec.option.timestep = c.dt / (PHYSICAL_SUBSTEPS if c.variant == "physical" else 1)
        l1, l2, l3 = c.link_lengths
        spec.geom("base").fromto = [0, 0, 0, 0, 0, l1]
        spec.body("upper_arm").pos = [0, 0, l1]
        spec.geom("upper_arm").fromto = [0, 0, 0, l2, 0, 0]
        spec.body("forearm").pos = [l2, 0, 0]
        spec.geom("forearm").fromto = [0, 0, 0, l3, 0, 0]
        spec.site("end_effector").pos = [l3, 0, 0]
        if c.variant == "physical":
            spec.option.gravity = [0, 0, -9.81]
            for name, mass, length in (("base", 0.5, l1), ("upper_arm", 0.3, l2), ("forearm", 0.3, l3)):
                body = spec.body(name)
                body.mass = mass
                body.ipos = [0, 0, length / 2] if name == "base" else [length / 2, 0, 0]
                moment = mass * length**2 / 12.0
                body.inertia = [1e-4, moment, moment] if name != "base" else [moment, moment, 1e-4]
        model = spec.compile()
        if c.variant == "physical":
            model.dof_armature[:] = 0.05
            model.dof_damping[:] = 0.1
            model.actuator_gear[:, 0] = 5.0
        # the closed form's per-joint constants, read from the model that mjx steps
        self._armature = np.asarray(model.dof_armature, np.float32).copy()
        self._damping = np.asarray(model.dof_damping, np.float32).copy()
        self._gear = np.asarray(model.actuator_gear[:, 0], np.float32).copy()
        return model

    @property
    def eval_goals(self) -> np.ndarray:
        return self._eval_goal.copy()

    def goal_marker(self, goal):
        return np.asarray(goal[:3])

    def _sample(self, key):
        c = self.config
        k_q, k_v, k_g = jax.random.split(key, 3)
        qpos = jax.random.uniform(k_q, (3,), minval=-c.init_angle_range, maxval=c.init_angle_range)
        qvel = jax.random.uniform(k_v, (3,), minval=-c.init_velocity_range, maxval=c.init_velocity_range)
        goal = jax.random.uniform(k_g, (3,), minval=jnp.asarray(c.goal_low), maxval=jnp.asarray(c.goal_high))
        return qpos, qvel, goal

    def _data(self, qpos, qvel):
        return JointState(jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32))

    def _sample_initial(self, key):
        qpos, qvel, goal = self._sample(key)
        return self._data(qpos, qvel), goal

    def _eval_initial(self, index):
        return (
            self._data(jnp.asarray(self._eval_qpos)[index], jnp.asarray(self._eval_qvel)[index]),
            jnp.asarray(self._eval_goal)[index],
        )

    def _physics_step(self, data, action):
        if self.physics != "closed_form":
            return mjx_step(self.mjx_model, data, action, self.substeps, self._warp_data)
        torque = self._gear * action
        return rk4(lambda q, v: (torque - self._damping * v) / self._armature, data, self.dt)

    def _observe(self, data):
        q, v = data.qpos, data.qvel
        observation = jnp.concatenate([jnp.cos(q), jnp.sin(q), v]).astype(jnp.float32)
        return observation, forward_kinematics(q, self.config.link_lengths).astype(jnp.float32)
