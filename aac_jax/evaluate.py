"""Evaluation of a policy under many advisers, on the env's fixed episode set.

Every evaluation episode is deterministic (the policy's mode) and runs a fixed
horizon without stopping at success.  From each rollout come (REFERENCE.md section 4):

* ``final_error``: the authors' metric, ``|g_a - g_d|`` at the step where their
  episode would have ended (the first success/failure, else the horizon);
* ``steady_state_error``: the sound one, the mean of the env's steady-state
  error (position only for the mass-spring-damper) over the last N steps;
* ``success_rate``: the episode's first termination is a success;
* ``settling_time``: seconds until the steady-state error stays inside
  ``settle_band`` x its initial value (the horizon if it never does);
* ``itae``: integral of time x absolute error;
* ``episode_return``: the return up to the authors' episode end.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from aac_jax import observation as obs_lib
from aac_jax.sac import networks as nets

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


def rollout(env, networks: nets.Networks, actor_params, adviser, episode_index, horizon: int, unroll: int = 1):
    """A deterministic fixed-horizon rollout; returns (initial_state, Trace with a leading time axis)."""
    first = env.eval_reset(episode_index, adviser)

    def body(state, _):
        x = obs_lib.extended(state.obs.observation, state.obs.achieved_goal, state.synthetic_error)
        action = nets.deterministic_action(networks, actor_params, x)
        nxt = env.step(state, action, adviser)
        ag, g = nxt.obs.achieved_goal, nxt.obs.desired_goal
        trace = Trace(
            goal_error=env.goal_error(ag, g),
            steady_state_error=env.steady_state_error(ag, g),
            reward=nxt.reward,
            terminated=nxt.terminated,
            success=nxt.success,
            achieved_goal=ag,
            synthetic_error=nxt.synthetic_error,
        )
        return nxt, trace

    _, trace = jax.lax.scan(body, first, None, length=horizon, unroll=unroll)
    return first, trace


def episode_metrics(env, first, trace: Trace, window: int, settle_band: float) -> EvalMetrics:
    """Reduce one rollout's Trace to its metrics."""
    horizon = trace.goal_error.shape[0]
    t = jnp.arange(horizon)
    ended = jnp.logical_or(trace.terminated, t == horizon - 1)
    end = jnp.argmax(ended)  # first step at which the authors' episode stops
    final_error = trace.goal_error[end]
    success = trace.success[end] & trace.terminated[end]
    before_end = t <= end
    episode_return = jnp.sum(jnp.where(before_end, trace.reward, 0.0))
    steady = jnp.mean(trace.steady_state_error[horizon - window:])
    initial = env.steady_state_error(first.obs.achieved_goal, first.obs.desired_goal)
    band = settle_band * jnp.maximum(initial, 1e-6)
    outside = trace.steady_state_error > band
    last_outside = jnp.max(jnp.where(outside, t, -1))
    settling_time = (last_outside + 1).astype(jnp.float32) * env.dt
    time = (t + 1).astype(jnp.float32) * env.dt
    itae = jnp.sum(time * trace.steady_state_error) * env.dt
    return EvalMetrics(
        final_error=final_error,
        steady_state_error=steady,
        success_rate=success.astype(jnp.float32),
        settling_time=settling_time,
        itae=itae,
        episode_return=episode_return,
    )


def evaluate(env, networks: nets.Networks, actor_params, advisers, horizon: int, window: int,
             settle_band: float, unroll: int = 1) -> EvalMetrics:
    """Metrics of every (adviser, evaluation episode): arrays of shape (n_advisers, n_episodes)."""
    episodes = jnp.arange(env.num_eval_episodes)

    def one(adviser, index):
        first, trace = rollout(env, networks, actor_params, adviser, index, horizon, unroll)
        return episode_metrics(env, first, trace, window, settle_band)

    per_episode = jax.vmap(one, in_axes=(None, 0))
    return jax.vmap(per_episode, in_axes=(0, None))(advisers, episodes)


def summarise(metrics: EvalMetrics) -> EvalMetrics:
    """Mean over the evaluation episodes (last axis)."""
    return EvalMetrics(*[jnp.mean(m, axis=-1) for m in metrics])
