"""A Gymnasium adapter, so that Gymnasium tooling and Stable-Baselines3 can use our envs.

``aac_jax.envs.gymnasium.make(name, variant="paper", **overrides)`` returns a
``gymnasium.Env`` with a Dict observation space (``observation``,
``achieved_goal``, ``desired_goal``), actions in [-1, 1], ``info["is_success"]``,
and the goal-env methods ``compute_reward``, ``compute_terminated`` and
``compute_truncated``, vectorised over a batch, that HER implementations call.
They delegate to the env's own rules, so a relabelled reward equals the env's.
Seeding goes through ``reset(seed=...)``.  Each step runs the jitted JAX env.

``Advised(env, adviser)`` puts an adviser in front of the policy of any Gymnasium goal env
(this adapter's or a third party's): AAC for policies trained by other libraries.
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

    @property
    def dt(self) -> float:
        """Seconds per step (what an adviser integrates over)."""
        return self.env.dt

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


GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")


class Advised(gymnasium.Wrapper):
    """AAC for any Gymnasium goal env: an adviser between the env and its policy.

    ``Advised(env, adviser, dt=None)`` wraps an env whose observation is the goal-env Dict
    (``observation``, ``achieved_goal``, ``desired_goal``), ours or a third party's.  At every
    reset and step the adviser (any :class:`aac_jax.core.adviser.Adviser`, or a spec: gains
    ``(kp, ki, kd[, T])``, an ``AdaptiveGains``) takes the
    goal error ``e = desired_goal - achieved_goal`` and returns the synthetic error ``eps``;
    the policy is shown the fake goal ``achieved_goal - eps`` as its ``desired_goal``, so
    ``achieved_goal - desired_goal`` is ``eps``, as in the envs' own advised step.  The
    adviser's memory starts from zero with every episode.  Rewards, ``info`` and the env
    itself are untouched: the real goal is ``real_goal``, the last synthetic error
    ``synthetic_error``.  ``dt`` defaults to the env's own (``env.unwrapped.dt``).
    """

    def __init__(self, env: gymnasium.Env, adviser, dt: Optional[float] = None):
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or any(k not in space.spaces for k in GOAL_KEYS):
            raise ValueError(f"Advised needs a goal env with a Dict observation of {', '.join(GOAL_KEYS)}, got {space}")
        goal = space["desired_goal"]
        if goal.shape != space["achieved_goal"].shape or len(goal.shape) != 1:
            raise ValueError(f"achieved_goal and desired_goal must be vectors of one shape, got {space}")
        from aac_jax.core import adviser as adviser_lib

        if not isinstance(adviser, adviser_lib.Adviser):
            adviser = adviser_lib.build(adviser)
        dt = dt if dt is not None else getattr(env.unwrapped, "dt", None)
        if dt is None or not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"Advised needs the env's control step: pass dt (> 0), got {dt!r}")
        self.adviser, self.dt, self.goal_size = adviser, float(dt), int(goal.shape[0])
        self._apply = jax.jit(lambda memory, error: adviser.apply(memory, error, self.dt))
        self._memory = None
        self.real_goal = None
        self.synthetic_error = None

    def _advise(self, obs: dict) -> dict:
        achieved = np.asarray(obs["achieved_goal"], np.float32)
        self.real_goal = np.asarray(obs["desired_goal"], np.float32)
        synthetic, self._memory = self._apply(self._memory, self.real_goal - achieved)
        self.synthetic_error = np.asarray(synthetic, np.float32)
        dtype = self.observation_space["desired_goal"].dtype
        return dict(obs, desired_goal=(achieved - self.synthetic_error).astype(dtype))

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._memory = self.adviser.init(self.goal_size)
        return self._advise(obs), info

    def step(self, action):
        if self._memory is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._advise(obs), reward, terminated, truncated, info
