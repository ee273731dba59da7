"""A Gymnasium adapter, so that Gymnasium tooling and Stable-Baselines3 can use our envs.

``aac_jax.envs.gymnasium.make(name, variant="paper", **overrides)`` returns a
``gymnasium.Env`` with a Dict observation space (``observation``,
``achieved_goal``, ``desired_goal``), actions in [-1, 1], ``info["is_success"]``,
and the goal-env methods ``compute_reward``, ``compute_terminated`` and
``compute_truncated``, vectorised over a batch, that HER implementations call.
They delegate to the env's own rules, so a relabelled reward equals the env's.
Seeding goes through ``reset(seed=...)``.  Each step runs the jitted JAX env.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium
import jax
import numpy as np
from gymnasium import spaces

from aac_jax import envs as envs_lib

MISSING_INFO = (
    "the info dicts lack '{key}': the reward needs the step's action and next observation. "
    "With Stable-Baselines3 pass replay_buffer_kwargs=dict(copy_info_dict=True) to HerReplayBuffer."
)


def _stack(info, key: str, size: int, batch_shape) -> np.ndarray:
    """Field ``key`` of one info dict or of an array/list of them, shaped batch_shape + (size,)."""
    try:
        if isinstance(info, dict):
            value = np.asarray(info[key], np.float32)
        else:
            value = np.stack([np.asarray(i[key], np.float32) for i in np.ravel(info)])
    except KeyError:
        raise KeyError(MISSING_INFO.format(key=key)) from None
    return value.reshape(tuple(batch_shape) + (size,))


class GoalEnv(gymnasium.Env):
    """One AAC-JAX env behind the Gymnasium API."""

    metadata = {"render_modes": []}

    def __init__(self, name: str, variant: str = "paper", **overrides):
        self.env = envs_lib.make(name, variant=variant, **overrides)
        e = self.env
        # finite (if loose) bounds: Gymnasium warns on infinite ones
        box = lambda n: spaces.Box(-1e6, 1e6, (n,), np.float32)  # noqa: E731
        self.observation_space = spaces.Dict(
            {
                "observation": box(e.observation_size),
                "achieved_goal": box(e.goal_size),
                "desired_goal": box(e.goal_size),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (e.action_size,), np.float32)
        self._reset = jax.jit(e.reset)
        self._step = jax.jit(e.step)
        self._state = None
        self._compute_reward = jax.jit(e.compute_reward)

    def _obs(self, state) -> dict:
        o = state.obs
        return {
            "observation": np.asarray(o.observation, np.float32),
            "achieved_goal": np.asarray(o.achieved_goal, np.float32),
            "desired_goal": np.asarray(o.desired_goal, np.float32),
        }

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        key = jax.random.PRNGKey(int(self.np_random.integers(0, 2**31 - 1)))
        self._state = self._reset(key)
        obs = self._obs(self._state)
        info = {
            "is_success": bool(self._state.success),
            "action": np.zeros(self.env.action_size, np.float32),
            "next_observation": obs["observation"],
        }
        return obs, info

    def step(self, action):
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, np.float32).reshape(self.env.action_size)
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action}")
        self._state = self._step(self._state, np.clip(action, -1.0, 1.0))
        obs = self._obs(self._state)
        info = {
            "is_success": bool(self._state.success),
            "action": np.clip(action, -1.0, 1.0),
            "next_observation": obs["observation"],
        }
        return obs, float(self._state.reward), bool(self._state.terminated), bool(self._state.truncated), info

    # goal-env methods, vectorised over any batch of goals
    def compute_reward(self, achieved_goal, desired_goal, info: Any):
        ag = np.asarray(achieved_goal, np.float32)
        batch = ag.shape[:-1]
        action = _stack(info, "action", self.env.action_size, batch)
        observation = _stack(info, "next_observation", self.env.observation_size, batch)
        reward = np.asarray(self._compute_reward(ag, np.asarray(desired_goal, np.float32), action, observation))
        return reward.astype(np.float32) if batch else float(reward)

    def compute_terminated(self, achieved_goal, desired_goal, info: Any):
        ag = np.asarray(achieved_goal, np.float32)
        observation = _stack(info, "next_observation", self.env.observation_size, ag.shape[:-1])
        done = np.logical_or(
            np.asarray(self.env.is_success(ag, np.asarray(desired_goal, np.float32))),
            np.asarray(self.env.is_failure(observation)),
        )
        return done if ag.shape[:-1] else bool(done)

    def compute_truncated(self, achieved_goal, desired_goal, info: Any):
        """Truncation depends on the step count only, never on the goal."""
        shape = np.asarray(achieved_goal).shape[:-1]
        return np.zeros(shape, bool) if shape else False


def make(name: str, variant: str = "paper", **overrides) -> GoalEnv:
    """A Gymnasium env for the registered AAC-JAX env ``name``."""
    return GoalEnv(name, variant=variant, **overrides)
