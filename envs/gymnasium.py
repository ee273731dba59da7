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

import warnings
from typing import Any, Optional

import gymnasium
import gymnasium.utils
import jax
import numpy as np
from gymnasium import spaces

from aac_jax import envs as envs_lib
from aac_jax.errors import BadInput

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


class GymnasiumGoalEnv(gymnasium.Env):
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
            raise BadInput(f"action must be finite, got {action}")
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
        done = np.asarray(self.env.is_terminal(ag, np.asarray(desired_goal, np.float32), observation))
        return done if ag.shape[:-1] else bool(done)

    def compute_truncated(self, achieved_goal, desired_goal, info: Any):
        """Truncation depends on the step count only, never on the goal."""
        shape = np.asarray(achieved_goal).shape[:-1]
        return np.zeros(shape, bool) if shape else False


def make(name: str, variant: str = "paper", **overrides) -> GymnasiumGoalEnv:
    """A Gymnasium env for the registered AAC-JAX env ``name``."""
    return GymnasiumGoalEnv(name, variant=variant, **overrides)


GOAL_KEYS = ("observation", "achieved_goal", "desired_goal")


ACTION_REPEAT_ATTRIBUTES = ("action_repeat", "frame_skip", "frameskip", "repeat", "n_repeat", "num_repeats")
"""Attributes by which a wrapper says it repeats each action: behind one, the env's own dt is not the
policy's control step, so Advised refuses to guess it."""


def _real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def find_dt(env: gymnasium.Env, dt=None) -> tuple[float, str]:
    """``(control step, where it was found)`` of a Gymnasium env, in this order: the explicit
    ``dt``; a wrapper of the chain that declares ``dt``; ``env.unwrapped.dt``; a simulator's step
    (MuJoCo's ``model.opt.timestep`` times ``frame_skip``, or ``sim.dt``).  BadInput, listing what
    was tried, when none is found, when it is not a finite number > 0, or when a wrapper repeats
    actions without declaring its dt."""
    tried = []

    def checked(value, where):
        if not _real(value) or not np.isfinite(value) or value <= 0:
            raise BadInput(f"Advised: the control step dt from {where} must be a finite number > 0, got {value!r}")
        return float(value), where

    if dt is not None:
        return checked(dt, "the dt argument")
    tried.append("the dt argument")
    layer = env
    while isinstance(layer, gymnasium.Wrapper) and layer is not layer.unwrapped:
        name = type(layer).__name__
        declared = vars(layer).get("dt", getattr(type(layer), "dt", None))
        if declared is not None and not callable(declared):
            return checked(layer.dt, f"wrapper {name}.dt")
        repeats = [a for a in ACTION_REPEAT_ATTRIBUTES if _real(vars(layer).get(a)) and vars(layer)[a] != 1]
        if repeats:
            raise BadInput(
                f"Advised: wrapper {name} repeats actions ({repeats[0]}={vars(layer)[repeats[0]]}) but declares no dt, "
                "so the env's own step is not the policy's; pass dt= (the step between two policy actions)"
            )
        tried.append(f"wrapper {name}.dt")
        layer = layer.env
    base = env.unwrapped
    value = getattr(base, "dt", None)
    if value is not None:
        return checked(value, "env.unwrapped.dt")
    tried.append("env.unwrapped.dt")
    model, frame_skip = getattr(base, "model", None), getattr(base, "frame_skip", 1)
    timestep = getattr(getattr(model, "opt", None), "timestep", None)
    if timestep is not None:
        return checked(float(timestep) * float(frame_skip), "env.unwrapped.model.opt.timestep x frame_skip")
    tried.append("env.unwrapped.model.opt.timestep x frame_skip")
    sim = getattr(base, "sim", None)
    if getattr(sim, "dt", None) is not None:
        return checked(sim.dt, "env.unwrapped.sim.dt")
    tried.append("env.unwrapped.sim.dt")
    raise BadInput(f"Advised needs the env's control step: pass dt (> 0); tried {', '.join(tried)}")


class Advised(gymnasium.Wrapper, gymnasium.utils.RecordConstructorArgs):
    """AAC for any Gymnasium goal env: an adviser between the env and its policy.

    ``Advised(env, adviser, dt=None, clip_goal=False)`` wraps an env whose observation is the
    goal-env Dict (``observation``, ``achieved_goal``, ``desired_goal``), ours or a third
    party's.  At every reset and step the adviser (any :class:`aac_jax.advising.adviser.Adviser`,
    or a spec of any kind: gains ``(kp, ki, kd[, T])``, ``adaptive:...``, ``antiwindup:...``) takes the goal error
    ``e = desired_goal - achieved_goal`` and returns the synthetic error ``eps``; the policy is
    shown the fake goal ``achieved_goal - eps`` as its ``desired_goal``, so ``achieved_goal -
    desired_goal`` is ``eps``, as in the envs' own advised step.  The adviser's memory starts
    from zero with every episode.  Rewards, ``info`` and the env itself are untouched: the real
    goal is ``real_goal``, the last synthetic error ``synthetic_error``.  An attitude or pose
    adviser (``attitude:KP,KI,SIGMA`` for unit-quaternion goals, ``pose:.../...`` for 7-D ones)
    shows its goal directly (:class:`aac_jax.advising.adviser.GoalAdviser`); ``synthetic_error`` is then
    ``achieved_goal - shown``.

    * ``dt``: see :func:`find_dt` for where it is looked for when not given (``dt_source`` says).
    * ``clip_goal``: clip the shown goal into the env's ``desired_goal`` space; without it a
      warning is given once when the shown goal leaves that space.
    * The shown goal keeps the env's dtype.  The wrapper records its arguments, so
      ``gymnasium.make(advised.spec)`` builds it again for a registered env.

    **Not for HER training.**  A replay buffer filled through this wrapper stores the fake goal
    as ``desired_goal`` while the rewards were computed by the env with the real goal, and HER
    relabels with ``compute_reward`` on the stored goals: the two no longer agree.  Train on the
    plain env (as the paper does: the adviser acts only at evaluation, or on the behaviour
    policy's input inside AAC-JAX's own trainer), and put ``Advised`` in front of the trained policy.
    """

    def __init__(self, env: gymnasium.Env, adviser, dt: Optional[float] = None, clip_goal: bool = False):
        gymnasium.utils.RecordConstructorArgs.__init__(self, adviser=adviser, dt=dt, clip_goal=clip_goal)
        gymnasium.Wrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, spaces.Dict) or any(k not in space.spaces for k in GOAL_KEYS):
            raise BadInput(f"Advised needs a goal env with a Dict observation of {', '.join(GOAL_KEYS)}, got {space}")
        goal = space["desired_goal"]
        if goal.shape != space["achieved_goal"].shape or len(goal.shape) != 1:
            raise BadInput(f"achieved_goal and desired_goal must be vectors of one shape, got {space}")
        self.dt, self.dt_source = find_dt(env, dt)
        self.goal_size, self.clip_goal = int(goal.shape[0]), bool(clip_goal)
        self._goal_space = goal
        self._warned_space = False
        self.set_adviser(adviser)

    def set_adviser(self, adviser) -> None:
        """Put another adviser (or spec) in front; it takes effect at the next ``reset``.  A vector
        env's workers switch with ``vector_env.call("set_adviser", spec)``, so one set of worker
        processes can evaluate a whole grid."""
        from aac_jax.advising import adviser as adviser_lib

        if not adviser_lib.is_adviser(adviser):
            adviser = adviser_lib.build(adviser)
        adviser.init(self.goal_size)  # an attitude or pose adviser checks the goal's size here
        self.adviser = adviser
        self._euclidean = adviser_lib.is_euclidean(adviser)
        if self._euclidean:
            self._apply = jax.jit(lambda memory, error: adviser.apply(memory, error, self.dt))
        else:
            self._show = jax.jit(lambda memory, achieved, desired: adviser.show(memory, achieved, desired, self.dt))
        self._memory = None
        self.real_goal = None
        self.synthetic_error = None

    def _advise(self, obs: dict) -> dict:
        dtype = self._goal_space.dtype
        achieved = np.asarray(obs["achieved_goal"], dtype)
        self.real_goal = np.asarray(obs["desired_goal"], dtype)
        if self._euclidean:
            synthetic, self._memory = self._apply(self._memory, np.asarray(self.real_goal - achieved, np.float32))
            self.synthetic_error = np.asarray(synthetic, dtype)
            shown = (achieved - self.synthetic_error).astype(dtype)
        else:  # a goal on the rotation group: shown as the adviser makes it
            shown, self._memory = self._show(
                self._memory, achieved.astype(np.float32), self.real_goal.astype(np.float32)
            )
            shown = np.asarray(shown, dtype)
            self.synthetic_error = achieved - shown
        if isinstance(self._goal_space, spaces.Box) and not self._goal_space.contains(shown):
            if self.clip_goal:
                shown = np.clip(shown, self._goal_space.low, self._goal_space.high).astype(dtype)
            elif not self._warned_space:
                self._warned_space = True
                warnings.warn(
                    "Advised: the goal shown to the policy left the env's desired_goal space "
                    f"[{self._goal_space.low}, {self._goal_space.high}]; pass clip_goal=True to clip it",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return dict(obs, desired_goal=shown)

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self._memory = self.adviser.init(self.goal_size)
        return self._advise(obs), info

    def step(self, action):
        if self._memory is None:
            raise RuntimeError("call reset() before step()")
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._advise(obs), reward, terminated, truncated, info
