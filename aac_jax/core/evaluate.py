"""Evaluation of a policy under many advisers, on the env's fixed episode set.

Every evaluation episode is deterministic (the policy's mode) and runs a fixed
horizon without stopping at success.  From each rollout come (docs/method.md, evaluation):

* ``final_error``: the authors' metric, ``|g_a - g_d|`` at the step where their
  episode would have ended (the first success/failure, else the horizon);
* ``steady_state_error``: the sound one, the mean of the env's steady-state
  error (position only for the mass-spring-damper) over the last N steps;
* ``success_rate``: the episode's first termination is a success;
* ``settling_time``: seconds until the steady-state error stays inside
  ``settle_band`` x its initial value (the horizon if it never does);
* ``itae``: integral of time x absolute error;
* ``episode_return``: the return up to the authors' episode end.

A policy here is a function of the extended observation, ``policy(x) -> action``: what
an agent's ``policy(actor_params)`` gives (:mod:`aac_jax.agents.base`).

The same metrics come from an evaluation in lockstep with training (:class:`LockstepEval`):
the grid of (adviser x episode) env states advances one step with each training step, in
the training env's own batched step, so it adds no sequential chain of its own.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.core import observation as obs_lib

SETTLE_BAND = 0.05
"""The settling band every metric uses unless told otherwise: a fraction of the initial error."""

METRICS = ("final_error", "steady_state_error", "success_rate", "settling_time", "itae", "episode_return")


class EvalMetrics(NamedTuple):
    """Per-episode evaluation metrics; leading axes follow the vmaps (advisers, episodes)."""

    final_error: jax.Array
    steady_state_error: jax.Array
    success_rate: jax.Array
    settling_time: jax.Array
    itae: jax.Array
    episode_return: jax.Array


class Trace(NamedTuple):
    """What one evaluation step records."""

    goal_error: jax.Array
    steady_state_error: jax.Array
    reward: jax.Array
    terminated: jax.Array
    success: jax.Array
    achieved_goal: jax.Array
    synthetic_error: jax.Array


def policy_input(state):
    """The actor's extended observation of an env state, with the adviser's synthetic error."""
    return obs_lib.extended(state.obs.observation, state.obs.achieved_goal, state.synthetic_error)


def record(env, nxt) -> Trace:
    """What an evaluation step records of the state it reached."""
    ag, g = nxt.obs.achieved_goal, nxt.obs.desired_goal
    return Trace(
        goal_error=env.goal_error(ag, g),
        steady_state_error=env.steady_state_error(ag, g),
        reward=nxt.reward,
        terminated=nxt.terminated,
        success=nxt.success,
        achieved_goal=ag,
        synthetic_error=nxt.synthetic_error,
    )


def run_steps(env, act, adviser, first, record, length=None, xs=None, unroll: int = 1):
    """The one rollout loop of the package: from ``first``, ``length`` steps (or one per ``xs``).

    Each step takes ``action = act(state, x)`` and ``nxt = env.step(state, action, adviser)``
    and keeps ``record(state, x, nxt)``, where ``x`` is that step's entry of ``xs`` (None
    without ``xs``).  Returns ``(last state, records stacked on a leading time axis)``.
    Evaluation, the stability tools, rendering and the flight simulator all roll out here.
    """

    def body(state, x):
        nxt = env.step(state, act(state, x), adviser)
        return nxt, record(state, x, nxt)

    return jax.lax.scan(body, first, xs, length=length, unroll=unroll)


def deterministic_policy(policy):
    """``act(state, _)`` of run_steps: ``policy`` on the state's extended observation."""
    return lambda state, _: policy(policy_input(state))


def rollout(env, policy, adviser, episode_index, horizon: int, unroll: int = 1):
    """A deterministic fixed-horizon rollout of evaluation episode ``episode_index``;
    returns (initial_state, Trace with a leading time axis)."""
    first = env.eval_reset(episode_index, adviser)
    _, trace = run_steps(
        env,
        deterministic_policy(policy),
        adviser,
        first,
        lambda state, x, nxt: record(env, nxt),
        length=horizon,
        unroll=unroll,
    )
    return first, trace


def itae(error: jax.Array, dt: float) -> jax.Array:
    """Integral of time-weighted absolute error over an episode's per-step error (leading time
    axis; step k at time (k + 1) dt): evaluation's and the gain search's one ITAE."""
    time = (jnp.arange(error.shape[0]) + 1.0) * dt
    return jnp.sum(time * error) * dt


def settling_threshold(initial_error: jax.Array, settle_band: float) -> jax.Array:
    """The band an episode settles into: ``settle_band`` of its initial error (floored at 1e-6, so
    that an episode starting on its goal has a band at all)."""
    return settle_band * jnp.maximum(initial_error, 1e-6)


def episode_metrics(env, first, trace, window: int, settle_band: float) -> EvalMetrics:
    """Reduce one rollout's trace (a Trace or a MetricTrace, leading time axis) to its metrics."""
    horizon = trace.goal_error.shape[0]
    t = jnp.arange(horizon)
    ended = jnp.logical_or(trace.terminated, t == horizon - 1)
    end = jnp.argmax(ended)  # first step at which the authors' episode stops
    final_error = trace.goal_error[end]
    success = trace.success[end]
    if env.terminates_on_success:  # the authors' rule: success is an episode that ended on it
        success = success & trace.terminated[end]
    before_end = t <= end
    episode_return = jnp.sum(jnp.where(before_end, trace.reward, 0.0))
    steady = jnp.mean(trace.steady_state_error[horizon - window :])
    initial = env.steady_state_error(first.obs.achieved_goal, first.obs.desired_goal)
    band = settling_threshold(initial, settle_band)
    outside = trace.steady_state_error > band
    last_outside = jnp.max(jnp.where(outside, t, -1))
    settling_time = (last_outside + 1).astype(jnp.float32) * env.dt
    return EvalMetrics(
        final_error=final_error,
        steady_state_error=steady,
        success_rate=success.astype(jnp.float32),
        settling_time=settling_time,
        itae=itae(trace.steady_state_error, env.dt),
        episode_return=episode_return,
    )


class MetricTrace(NamedTuple):
    """The per-step scalars that episode_metrics reduces: what an evaluation in lockstep keeps."""

    goal_error: jax.Array
    steady_state_error: jax.Array
    reward: jax.Array
    terminated: jax.Array
    success: jax.Array


def metric_trace(trace: Trace) -> MetricTrace:
    return MetricTrace(*(getattr(trace, name) for name in MetricTrace._fields))


def evaluation_grid(env, advisers):
    """Every (adviser, evaluation episode) pair, adviser-major, as flat batches of length A x E.

    Returns ``(advisers repeated per episode, episode indices)``.
    """
    episodes = env.num_eval_episodes
    count = jax.tree.leaves(advisers)[0].shape[0]
    repeated = jax.tree.map(lambda x: jnp.repeat(x, episodes, axis=0), advisers)
    return repeated, jnp.tile(jnp.arange(episodes), count)


def grid_metrics(env, advisers, trace: MetricTrace, window: int, settle_band: float) -> EvalMetrics:
    """Metrics of a flat evaluation grid's trace, fields (horizon, A x E), reshaped to (A, E)."""
    grid_advisers, episodes = evaluation_grid(env, advisers)
    first = jax.vmap(env.eval_reset)(episodes, grid_advisers)
    metrics = jax.vmap(lambda f, tr: episode_metrics(env, f, tr, window, settle_band), in_axes=(0, 1))(first, trace)
    count = jax.tree.leaves(advisers)[0].shape[0]
    return jax.tree.map(lambda m: m.reshape((count, env.num_eval_episodes)), metrics)


def evaluate(env, policy, advisers, horizon: int, window: int, settle_band: float, unroll: int = 1) -> EvalMetrics:
    """Metrics of every (adviser, evaluation episode) of ``policy``: arrays of shape (n_advisers, n_episodes)."""
    episodes = jnp.arange(env.num_eval_episodes)

    def one(adviser, index):
        first, trace = rollout(env, policy, adviser, index, horizon, unroll)
        return episode_metrics(env, first, trace, window, settle_band)

    per_episode = jax.vmap(one, in_axes=(None, 0))
    return jax.vmap(per_episode, in_axes=(0, None))(advisers, episodes)


# ---- the evaluation in lockstep with training ------------------------------------------------


@struct.dataclass
class LockstepEval:
    """An evaluation that runs alongside training: the flat (adviser x episode) grid of env states."""

    actor_params: Any
    """The snapshot of the actor being evaluated (the weights at the end of the last chunk)."""
    advisers: Any
    """The evaluation adviser of every grid entry (A x E)."""
    env_state: Any
    """The grid's env states, leading axis A x E."""
    trace: MetricTrace
    """Per-step scalars so far, fields (eval_horizon, A x E)."""


def _with_first(one, many):
    """Prepend one unbatched pytree to a batched one of the same structure."""
    return jax.tree.map(lambda a, b: jnp.concatenate([jnp.asarray(a)[None], b], axis=0), one, many)


def start_lockstep(env, actor_params, eval_advisers, horizon: int) -> LockstepEval:
    """The grid at the start of its episodes, evaluating ``actor_params``."""
    advisers, episodes = evaluation_grid(env, eval_advisers)
    grid = jax.vmap(env.eval_reset)(episodes, advisers)
    row = metric_trace(record(env, grid))
    trace = jax.tree.map(lambda r: jnp.zeros((horizon,) + r.shape, r.dtype), row)
    return LockstepEval(actor_params=actor_params, advisers=advisers, env_state=grid, trace=trace)


def lockstep_step(
    env, policy_of, evaluation: LockstepEval, current, action, train_adviser, t, horizon: int, interval: int,
    lanes: int = 0,
):  # fmt: skip
    """One env step of the training env (``current``, ``action``; ``lanes`` envs side by side when
    > 0) and of the whole evaluation grid, as one batch; ``t`` is the step's index within its chunk of
    ``interval`` steps.  Returns (next training state, grid).

    ``policy_of(actor_params)`` is the agent's deterministic policy.  Past ``horizon`` the grid
    runs on unrecorded; its last row stays as written."""
    grid = evaluation.env_state
    eval_action = policy_of(evaluation.actor_params)(policy_input(grid))
    if lanes:
        front = lambda batch, rest: jax.tree.map(lambda a, b: jnp.concatenate([a, b], axis=0), batch, rest)  # noqa: E731
        advisers = jax.tree.map(lambda a: jnp.broadcast_to(jnp.asarray(a), (lanes,) + jnp.shape(a)), train_adviser)
        stepped = jax.vmap(env.step)(
            front(current, grid), front(action, eval_action), front(advisers, evaluation.advisers)
        )
        nxt = jax.tree.map(lambda x: x[:lanes], stepped)
        grid = jax.tree.map(lambda x: x[lanes:], stepped)
    else:
        stepped = jax.vmap(env.step)(
            _with_first(current, grid),
            _with_first(action, eval_action),
            _with_first(train_adviser, evaluation.advisers),
        )
        nxt = jax.tree.map(lambda x: x[0], stepped)
        grid = jax.tree.map(lambda x: x[1:], stepped)
    row = metric_trace(record(env, grid))
    if horizon == interval:
        index = t
    else:
        index = jnp.minimum(t, horizon - 1)
        row = jax.tree.map(lambda new, buf: jnp.where(t < horizon, new, buf[index]), row, evaluation.trace)
    trace = jax.tree.map(lambda buf, r: jax.lax.dynamic_update_index_in_dim(buf, r, index, 0), evaluation.trace, row)
    return nxt, evaluation.replace(env_state=grid, trace=trace)
