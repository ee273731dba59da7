"""Small runs and a random policy that the test suite and the experiments share, so that each
is defined once (``tests/helpers.py`` and the scripts import them from here).

* :data:`SMALL_CONFIG`: a CPU-sized run that still learns the mass-spring-damper (the suite's
  trained policy, and the run the XLA:CPU hang was first seen in);
* :data:`BENCH_EVAL_ADVISERS`: the evaluation advisers the GPU benchmark and profile time;
* :func:`random_policy_metrics`: uniform random actions on an env's evaluation episodes, the
  floor a trained policy must beat;
* :func:`random_batch_rollout`: many envs stepped with random actions under jit and vmap (the
  batching test and ``experiments/bench_envs.py``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from aac_jax.core.config import Hyperparameters, TrainConfig

SMALL_CONFIG = TrainConfig(
    total_steps=6000,
    eval_interval=1000,
    eval_horizon=300,
    steady_state_window=50,
    learning_starts=500,
    buffer_size=20_000,
    hidden_sizes=(64, 64),
    env_overrides=(("max_steps", 300),),
    hyper=Hyperparameters(eval_advisers=((1.0, 0.0, 0.0, 0.1), (1.3, 0.1, 0.1, 0.1))),
)
"""A CPU-sized run that still learns the mass-spring-damper."""

BENCH_EVAL_ADVISERS = ((1.0, 0.0, 0.0, 0.1), (1.3, 0.0, 0.0, 0.1), (1.3, 0.1, 0.1, 0.1))
"""The benchmarks' evaluation advisers (naive, PID1, PID2-eval): the paper's per-episode evaluation."""


def random_policy_metrics(env, horizon: int, window: int, key) -> tuple[float, float]:
    """Mean steady-state error (over the last ``window`` steps) and mean return of uniform random
    actions on the env's evaluation episodes."""

    def episode(index, k):
        state = env.eval_reset(index)

        def body(s, kk):
            nxt = env.step(s, jax.random.uniform(kk, (env.action_size,), minval=-1, maxval=1))
            return nxt, (env.steady_state_error(nxt.obs.achieved_goal, nxt.obs.desired_goal), nxt.reward)

        _, (err, reward) = jax.lax.scan(body, state, jax.random.split(k, horizon))
        return jnp.mean(err[-window:]), jnp.sum(reward)

    indices = jnp.arange(env.num_eval_episodes)
    errs, rets = jax.jit(jax.vmap(episode))(indices, jax.random.split(key, env.num_eval_episodes))
    return float(jnp.mean(errs)), float(jnp.mean(rets))


def random_batch_rollout(env, adviser, n: int, steps: int):
    """A function of a key: ``n`` envs reset and stepped ``steps`` times with uniform random
    actions under ``adviser``, finished episodes auto-reset inside the scan. It returns the final
    batched state and, per step, whether every observation and reward was finite and how many
    episodes ended."""

    def run(key):
        k_reset, k_steps = jax.random.split(key)
        state = jax.vmap(lambda k: env.reset(k, adviser))(jax.random.split(k_reset, n))

        def body(s, k):
            k_act, k_auto = jax.random.split(k)
            action = jax.random.uniform(k_act, (n, env.action_size), minval=-1, maxval=1)
            nxt = jax.vmap(lambda st, a: env.step(st, a, adviser))(s, action)
            finite = jnp.all(jnp.isfinite(nxt.obs.observation)) & jnp.all(jnp.isfinite(nxt.reward))
            fresh = jax.vmap(lambda st, kk: env.auto_reset(st, kk, adviser))(nxt, jax.random.split(k_auto, n))
            return fresh, (finite, jnp.sum(nxt.done))

        return jax.lax.scan(body, state, jax.random.split(k_steps, steps))

    return run
