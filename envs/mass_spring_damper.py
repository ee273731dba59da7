"""The 2-D mass-spring-damper of the AAC paper, as a pure-functional JAX env (closed-form RK4 by default, MJX on request).

Per axis ``m x'' = f - c x' - k x`` with m = 0.5, c = 0.25, k = 0.25, integrated by
RK4 at the 0.05 s control step (docs/method.md, the three environments): by default that equation of the
MJCF model written out (``physics="closed_form"``, a few fused kernels), or MuJoCo's own
RK4 through ``mjx.step`` (``physics="mjx"``, or ``"mjx-warp"`` on MuJoCo Warp); the two agree to float32 rounding (tested).  Observation and
achieved goal are both ``(x, y, vx, vy)``; the desired goal is ``(gx, gy, 0, 0)``.
"""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from . import mjx_backend
from .base import GoalEnv, Rules
from .joints import PHYSICS, JointState, mjx_step, rk4
from .validation import COUNT, NONNEGATIVE, POSITIVE, validate

XML_PATH = os.path.join(os.path.dirname(__file__), "mass_spring_damper.xml")


@dataclasses.dataclass(frozen=True)
class MassSpringDamperConfig:
    """Constants of the mass-spring-damper; the defaults are the authors'."""

    dt: float = 0.05
    """Control step and RK4 step, in seconds."""
    physics: str = "closed_form"
    """closed_form (the model's equation, RK4 written out so it fuses), mjx (mjx.step) or mjx-warp
    (mjx.step on MuJoCo Warp: a CUDA GPU with warp-lang)."""
    mass: float = 0.5
    """Mass of the body, kg."""
    damping: float = 0.25
    """Viscous damping per axis, N s/m."""
    stiffness: float = 0.25
    """Spring stiffness per axis, N/m."""
    force_limit: float = 1.0
    """Actions in [-1, 1] map linearly to forces in [-force_limit, force_limit] N."""
    goal_range: float = 2.4
    """Goal positions are drawn from U(-goal_range, goal_range) per axis."""
    init_position_range: float = 2.4
    """Initial positions are drawn from U(-r, r) per axis."""
    init_velocity_range: float = 0.1
    """Initial velocities are drawn from U(-r, r) per axis."""
    success_position: float = 0.01
    """Success needs the position error below this."""
    success_velocity: float = 0.01
    """... and the velocity error below this."""
    failure_bound: float = 4.8
    """Failure when |x| or |y| exceeds this."""
    max_steps: int = 1000
    """Episodes truncate (not terminate) after this many steps."""
    distance_weight: float = 1.0
    """Weight of the squared position error in the step reward."""
    velocity_weight: float = 0.5
    """Weight of the squared velocity error in the step reward."""
    action_weight: float = 0.1
    """Weight of the action's norm in the step reward."""
    time_penalty: float = 1.0
    """Constant cost per step (before the dt scaling)."""
    success_bonus: float = 50.0
    """Reward added on success."""
    failure_penalty: float = 50.0
    """Reward subtracted on failure."""
    eval_goals: tuple = ((1.2, 1.2), (1.2, 0.0), (0.0, 1.2))
    """Fixed evaluation goals (x, y); every evaluation episode starts at rest at the origin."""


DEFAULT_CONFIG = MassSpringDamperConfig()
RANGES = {
    **dict.fromkeys(
        ("dt", "mass", "force_limit", "goal_range", "success_position", "success_velocity", "failure_bound"), POSITIVE
    ),
    **dict.fromkeys(
        (
            "damping",
            "stiffness",
            "init_position_range",
            "init_velocity_range",
            "distance_weight",
            "velocity_weight",
            "action_weight",
            "time_penalty",
            "success_bonus",
            "failure_penalty",
        ),
        NONNEGATIVE,
    ),
    "max_steps": COUNT,
}


# ---- the rules, shared by the env and by HER ---------------------------------
def compute_reward(achieved_goal, desired_goal, action, observation, config=DEFAULT_CONFIG):
    """``(-w_d d^2 - w_v v^2 - w_a |a| - c) dt + bonus*success - penalty*failure``.

    ``d`` and ``v`` are the position and velocity errors, ``a`` the unmapped action.
    Works on any leading batch shape.
    """
    diff = achieved_goal - desired_goal
    d2 = jnp.sum(jnp.square(diff[..., :2]), axis=-1)
    v2 = jnp.sum(jnp.square(diff[..., 2:4]), axis=-1)
    action_norm = jnp.linalg.norm(action, axis=-1)
    shaped = -config.distance_weight * d2 - config.velocity_weight * v2
    shaped = (shaped - config.action_weight * action_norm - config.time_penalty) * config.dt
    success = is_success(achieved_goal, desired_goal, config)
    failure = is_failure(observation, config)
    return (
        shaped
        + config.success_bonus * success.astype(jnp.float32)
        - config.failure_penalty * failure.astype(jnp.float32)
    )


def is_success(achieved_goal, desired_goal, config=DEFAULT_CONFIG):
    """Position error < success_position and velocity error < success_velocity."""
    diff = achieved_goal - desired_goal
    position_ok = jnp.linalg.norm(diff[..., :2], axis=-1) < config.success_position
    velocity_ok = jnp.linalg.norm(diff[..., 2:4], axis=-1) < config.success_velocity
    return jnp.logical_and(position_ok, velocity_ok)


def is_failure(observation, config=DEFAULT_CONFIG):
    """|x| or |y| beyond failure_bound."""
    return jnp.any(jnp.abs(observation[..., :2]) > config.failure_bound, axis=-1)


class MassSpringDamper(GoalEnv):
    """Position control of a 2-D mass-spring-damper (goal = position and velocity)."""

    config_ranges = RANGES
    config_choices = {"physics": PHYSICS}

    name = "mass_spring_damper"
    rules = Rules(compute_reward, is_success, is_failure)
    observation_size = 4
    goal_size = 4
    action_size = 2

    def __init__(self, config: MassSpringDamperConfig = DEFAULT_CONFIG):
        validate(self.name, config, self.config_ranges, self.config_choices)
        self.config = config
        self.dt = float(config.dt)
        self.max_steps = int(config.max_steps)
        goals = np.asarray(config.eval_goals, np.float32).reshape(-1, 2)
        self._eval_goals = np.concatenate([goals, np.zeros_like(goals)], axis=1)
        self.num_eval_episodes = len(goals)
        self.mj_model = self._build_model()
        mjx_backend.require(config.physics, self.name)
        if config.physics != "closed_form":  # the closed form needs no MJX model (nor MJX's slow import)
            # Built eagerly: created lazily inside a trace it would leak tracers.
            with jax.ensure_compile_time_eval():
                self.mjx_model, self._warp_data = mjx_backend.put_model(self.mj_model, config.physics)

    def _build_model(self) -> mujoco.MjModel:
        model = mujoco.MjModel.from_xml_path(XML_PATH)
        model.opt.timestep = self.config.dt
        model.jnt_stiffness[:] = self.config.stiffness
        model.dof_damping[:] = self.config.damping
        model.body_mass[model.body("mass").id] = self.config.mass
        model.actuator_gear[:, 0] = self.config.force_limit
        return model

    @property
    def eval_goals(self) -> np.ndarray:
        """The fixed evaluation goals, shape (num_eval_episodes, 4)."""
        return self._eval_goals.copy()

    steady_state_dims = (0, 1)
    """The positions: the velocity goal is always zero."""

    def steady_state_error(self, achieved_goal, desired_goal):
        """Position error only: the velocity goal is always zero."""
        return jnp.linalg.norm(achieved_goal[..., :2] - desired_goal[..., :2], axis=-1)

    def goal_marker(self, goal):
        return np.array([goal[0], goal[1], 0.1])

    # physics
    def _data(self, qpos, qvel):
        return JointState(jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32))

    def _sample_initial(self, key):
        k_pos, k_vel, k_goal = jax.random.split(key, 3)
        c = self.config
        qpos = jax.random.uniform(k_pos, (2,), minval=-c.init_position_range, maxval=c.init_position_range)
        qvel = jax.random.uniform(k_vel, (2,), minval=-c.init_velocity_range, maxval=c.init_velocity_range)
        goal_xy = jax.random.uniform(k_goal, (2,), minval=-c.goal_range, maxval=c.goal_range)
        goal = jnp.concatenate([goal_xy, jnp.zeros((2,))])
        return self._data(qpos, qvel), goal

    def _eval_initial(self, index):
        goal = jnp.asarray(self._eval_goals)[index]
        return self._data(jnp.zeros((2,)), jnp.zeros((2,))), goal

    def _physics_step(self, data, action):
        c = self.config
        if c.physics != "closed_form":
            return mjx_step(self.mjx_model, data, action, warp_data=self._warp_data)
        force = c.force_limit * action
        return rk4(lambda q, v: (force - c.damping * v - c.stiffness * q) / c.mass, data, self.dt)

    def _observe(self, data):
        state = jnp.concatenate([data.qpos, data.qvel]).astype(jnp.float32)
        return state, state
