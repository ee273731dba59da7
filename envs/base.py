"""The shared shape of AAC-JAX goal environments: a brax/MJX-style pure API.

Every env is a Python object holding static constants and an MJX model; all of
its methods are pure functions of their arguments, so they jit and vmap.

* ``reset(key, adviser=None) -> State``
* ``step(state, action, adviser=None) -> State``  (no reset; ``done`` flags set)
* ``auto_reset(state, key, adviser=None) -> State``  (new goal, adviser state zeroed)
* ``eval_reset(index, adviser=None) -> State``  (the env's fixed evaluation set)

The adviser (any :class:`aac_jax.advising.adviser.Adviser`, e.g. a ``PIDAdviser``) is an
argument rather than a field of the env so that its gains stay traced and can be vmapped; its memory
lives in ``State.adviser``.  ``State.synthetic_error`` is the adviser's output for
the current observation, i.e. the last block of the actor's extended observation.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.adviser import Adviser, PIDState
from aac_jax.errors import BadInput


class Rules(NamedTuple):
    """An env module's rule functions, each taking the env config as its last argument."""

    compute_reward: Any
    is_success: Any
    is_failure: Any


class GoalObs(NamedTuple):
    """A goal-conditioned observation, as in Gymnasium-Robotics."""

    observation: jax.Array
    achieved_goal: jax.Array
    desired_goal: jax.Array


@struct.dataclass
class State:
    """Everything an env carries from one step to the next."""

    data: Any
    """The physics state (an ``mjx.Data`` or an env-specific pytree)."""
    obs: GoalObs
    """The current goal-conditioned observation."""
    synthetic_error: jax.Array
    """The adviser's output for ``obs`` (``g_a - g_d`` when there is no adviser)."""
    adviser: Any
    """The adviser's memory (a PID's integral and filter), restarted at every episode start."""
    reward: jax.Array
    """Reward of the transition that led to this state (0 after a reset)."""
    terminated: jax.Array
    """True when the episode ended on success or failure (a real terminal)."""
    truncated: jax.Array
    """True when the episode hit the step limit without terminating (not a terminal)."""
    success: jax.Array
    """True when the success rule holds for ``obs``."""
    steps: jax.Array
    """Steps taken in the current episode."""

    @property
    def done(self) -> jax.Array:
        return jnp.logical_or(self.terminated, self.truncated)


def config_with_overrides(config_cls, name: str, overrides: dict):
    """Build a frozen env config, rejecting unknown fields with the list of valid ones."""
    valid = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise BadInput(f"unknown setting(s) {unknown} for env {name!r}; valid settings: {sorted(valid)}")
    return config_cls(**overrides)


class GoalEnv:
    """Base class; subclasses set the sizes and implement the physics hooks."""

    name: str = "goal_env"
    observation_size: int
    goal_size: int
    action_size: int
    dt: float
    max_steps: int
    num_eval_episodes: int

    rules: Rules
    """The env module's compute_reward / is_success / is_failure, shared by step and HER."""
    config: Any
    config_ranges: dict = {}
    """Config field -> the ``envs.validation.Range`` it must lie in (checked at ``make``; the help lists it)."""
    config_choices: dict = {}
    """Config field -> the values it may take (likewise)."""

    # ---- rules every env defines once, shared with HER --------------------
    def compute_reward(self, achieved_goal, desired_goal, action, observation):
        return self.rules.compute_reward(achieved_goal, desired_goal, action, observation, self.config)

    def is_success(self, achieved_goal, desired_goal):
        return self.rules.is_success(achieved_goal, desired_goal, self.config)

    def is_failure(self, observation):
        return self.rules.is_failure(observation, self.config)

    terminates_on_success: bool = True
    """Whether reaching the goal ends the episode (the paper's envs); False for envs that, like
    Gymnasium-Robotics' Fetch tasks, run every episode to its step limit."""

    def is_terminal(self, achieved_goal, desired_goal, observation):
        """The one termination rule, shared by ``step`` and HER: failure, or success where it ends episodes."""
        failure = self.is_failure(observation)
        if not self.terminates_on_success:
            return failure
        return jnp.logical_or(self.is_success(achieved_goal, desired_goal), failure)

    def physics_overflow(self, data) -> jax.Array:
        """The bits of a fixed-size physics buffer that ran out in this world since its episode
        started (0: none ran out).  Only MJX's warp backend has such buffers (envs/mjx_backend.py);
        a step after one ran out is not the model's physics, so its reward is NaN and a training
        run that sees one stops."""
        return jnp.zeros((), jnp.int32)

    def goal_error(self, achieved_goal, desired_goal):
        """The authors' error: the full norm of ``g_a - g_d``."""
        return jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)

    steady_state_dims: Optional[tuple] = None
    """The goal dimensions the steady-state error measures (None: all of them); what a verdict on
    an actor's error model judges by default."""

    def steady_state_error(self, achieved_goal, desired_goal):
        """The error the sound steady-state metric averages (defaults to the goal error)."""
        return self.goal_error(achieved_goal, desired_goal)

    # ---- physics hooks -----------------------------------------------------
    def _sample_initial(self, key) -> tuple[Any, jax.Array]:
        """Random ``(physics_state, desired_goal)`` from the training distribution."""
        raise NotImplementedError

    def _eval_initial(self, index) -> tuple[Any, jax.Array]:
        """``(physics_state, desired_goal)`` of fixed evaluation episode ``index``."""
        raise NotImplementedError

    def _physics_step(self, data, action) -> Any:
        """Advance the physics by one control step under an action in [-1, 1]."""
        raise NotImplementedError

    def _observe(self, data) -> tuple[jax.Array, jax.Array]:
        """``(observation, achieved_goal)`` of a physics state."""
        raise NotImplementedError

    # ---- the pure API --------------------------------------------------------
    def advise(self, adviser: Optional[Adviser], memory: PIDState, obs: GoalObs):
        """``(synthetic_error, new memory)`` of one adviser step on ``obs`` (``g_a - g_d`` without an adviser)."""
        if adviser is None:
            return obs.achieved_goal - obs.desired_goal, memory
        if not hasattr(adviser, "apply"):
            raise BadInput(
                f"{type(adviser).__name__} shows goals on the rotation group; {self.name}'s {self.goal_size}-D goal is "
                "Euclidean: use a PID, adaptive or antiwindup adviser"
            )
        error = obs.desired_goal - obs.achieved_goal
        return adviser.apply(memory, error, self.dt)

    def initial_adviser_memory(self, adviser: Optional[Adviser] = None):
        """The adviser's memory at an episode start: its own ``init``, or a PID's zeros without one."""
        if adviser is not None:
            return adviser.init(self.goal_size)
        return PIDState(
            integral=jnp.zeros((self.goal_size,), jnp.float32), filtered=jnp.zeros((self.goal_size,), jnp.float32)
        )

    def _start(self, data, goal, adviser) -> State:
        observation, achieved = self._observe(data)
        obs = GoalObs(observation, achieved, goal)
        synthetic_error, memory = self.advise(adviser, self.initial_adviser_memory(adviser), obs)
        return State(
            data=data,
            obs=obs,
            synthetic_error=synthetic_error,
            adviser=memory,
            reward=jnp.zeros((), jnp.float32),
            terminated=jnp.zeros((), bool),
            truncated=jnp.zeros((), bool),
            success=self.is_success(achieved, goal),
            steps=jnp.zeros((), jnp.int32),
        )

    def reset(self, key, adviser: Optional[Adviser] = None) -> State:
        data, goal = self._sample_initial(key)
        return self._start(data, goal, adviser)

    def eval_reset(self, index, adviser: Optional[Adviser] = None) -> State:
        data, goal = self._eval_initial(index)
        return self._start(data, goal, adviser)

    def step(self, state: State, action, adviser: Optional[Adviser] = None) -> State:
        action = jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        data = self._physics_step(state.data, action)
        observation, achieved = self._observe(data)
        goal = state.obs.desired_goal
        obs = GoalObs(observation, achieved, goal)
        success = self.is_success(achieved, goal)
        terminated = self.is_terminal(achieved, goal, observation)
        steps = state.steps + 1
        truncated = jnp.logical_and(steps >= self.max_steps, jnp.logical_not(terminated))
        synthetic_error, memory = self.advise(adviser, state.adviser, obs)
        return State(
            data=data,
            obs=obs,
            synthetic_error=synthetic_error,
            adviser=memory,
            reward=jnp.where(
                self.physics_overflow(data) != 0, jnp.nan, self.compute_reward(achieved, goal, action, observation)
            ),
            terminated=terminated,
            truncated=truncated,
            success=success,
            steps=steps,
        )

    def auto_reset(self, state: State, key, adviser: Optional[Adviser] = None) -> State:
        """Where ``state.done``, start a new episode: a new goal and a zeroed adviser."""
        fresh = self.reset(key, adviser)
        return jax.tree.map(lambda new, old: jnp.where(state.done, new, old), fresh, state)

    def goal_marker(self, goal):
        """Where to draw a goal in the MuJoCo scene (x, y, z), or None when a goal is no place."""
        return None

    # ---- description -----------------------------------------------------------
    def spaces(self) -> dict:
        """Sizes and bounds, for listings and adapters."""
        return {
            "observation": self.observation_size,
            "goal": self.goal_size,
            "action": self.action_size,
            "action_bounds": [-1.0, 1.0],
            "dt": self.dt,
            "max_steps": self.max_steps,
            "eval_episodes": self.num_eval_episodes,
        }
