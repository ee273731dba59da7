"""``point_line``: a point on a line pushed by a constant force, as an env of one's own.

``x'' = (u * force_limit + push - damping * x') / mass``, integrated by semi-implicit Euler at the
control step. The constant ``push`` is what a policy trained without it in its observation holds
against imperfectly: a steady-state error that an adviser's integral removes. Goal: the position
and zero velocity.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from aac_jax.envs import GoalEnv, Rules


@dataclasses.dataclass(frozen=True)
class PointLineConfig:
    """Constants of the point on a line."""

    dt: float = 0.1
    """Control step, s."""
    mass: float = 1.0
    """Mass of the point, kg."""
    damping: float = 0.5
    """Viscous damping, N s/m."""
    force_limit: float = 1.0
    """Actions in [-1, 1] push with up to this many N."""
    push: float = 0.2
    """The constant disturbing force, N."""
    goal_range: float = 1.0
    """Goals and starts are drawn from U(-r, r)."""
    success_radius: float = 0.02
    """Success: position and velocity errors below this."""
    failure_bound: float = 3.0
    """Failure: |x| beyond this."""
    max_steps: int = 100
    """Episodes truncate after this many steps."""
    eval_goals: tuple = (0.5, -0.5)
    """Fixed evaluation goals, each from rest at the origin."""


def compute_reward(achieved_goal, desired_goal, action, observation, config):
    diff = achieved_goal - desired_goal
    return -(diff[..., 0] ** 2 + 0.1 * diff[..., 1] ** 2) * config.dt + is_success(achieved_goal, desired_goal, config)


def is_success(achieved_goal, desired_goal, config):
    return jnp.all(jnp.abs(achieved_goal - desired_goal) < config.success_radius, axis=-1)


def is_failure(observation, config):
    return jnp.abs(observation[..., 0]) > config.failure_bound


class PointLine(GoalEnv):
    """Hold a point at a goal on a line against a constant push (goal = position and zero velocity)."""

    name = "point_line"
    config_class = PointLineConfig
    rules = Rules(compute_reward, is_success, is_failure)
    observation_size, goal_size, action_size = 2, 2, 1

    def __init__(self, config: PointLineConfig = PointLineConfig()):
        self.config, self.dt, self.max_steps = config, float(config.dt), int(config.max_steps)
        self.eval_goals = tuple(float(g) for g in config.eval_goals)
        self.num_eval_episodes = len(self.eval_goals)

    def _sample_initial(self, key):
        k_start, k_goal = jax.random.split(key)
        r = self.config.goal_range
        start = jnp.stack([jax.random.uniform(k_start, (), minval=-r, maxval=r), 0.0])
        goal = jnp.stack([jax.random.uniform(k_goal, (), minval=-r, maxval=r), 0.0])
        return start, goal

    def _eval_initial(self, index):
        return jnp.zeros(2), jnp.stack([jnp.asarray(self.eval_goals, jnp.float32)[index], 0.0])

    def _physics_step(self, data, action):
        c = self.config
        force = jnp.clip(action[0], -1.0, 1.0) * c.force_limit + c.push - c.damping * data[1]
        velocity = data[1] + force / c.mass * c.dt
        return jnp.stack([data[0] + velocity * c.dt, velocity])

    def _observe(self, data):
        return data, data
