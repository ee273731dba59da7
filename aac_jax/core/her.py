"""Hindsight Experience Replay at sampling time, under jit, with fixed shapes.

A sampled transition keeps its goal with probability ``1 - p`` and otherwise gets
the achieved goal of another step of *the same episode*:

* ``future``: a step in ``[t, end]`` (so the last step of an episode uses "final");
* ``final``: the episode's last step;
* ``episode``: any step of the episode.

The new reward comes from the env's own ``compute_reward``, and (by default) the
new done flag from its own success/failure rule, so they cannot drift from the env.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from aac_jax.core import replay
from aac_jax.errors import BadInput


class Batch(NamedTuple):
    """A training minibatch: the transitions with their (possibly new) goal and reward."""

    observation: jax.Array
    achieved_goal: jax.Array
    desired_goal: jax.Array
    synthetic_error: jax.Array
    action: jax.Array
    reward: jax.Array
    next_observation: jax.Array
    next_achieved_goal: jax.Array
    next_synthetic_error: jax.Array
    terminated: jax.Array
    relabelled: jax.Array


def goal_step(strategy: str, uniform, step, start, end):
    """Absolute step whose next achieved goal becomes the new goal.

    ``uniform`` in [0, 1) drives the choice; ``start <= step <= end``.
    """
    if strategy == "future":
        low, span = step, end - step + 1
    elif strategy == "episode":
        low, span = start, end - start + 1
    elif strategy == "final":
        return end
    else:
        raise BadInput(f"no goal step for HER strategy {strategy!r}")
    offset = jnp.minimum(jnp.floor(uniform * span).astype(jnp.int32), span - 1)
    return low + offset


def sample(
    key,
    buffer: replay.ReplayBuffer,
    num_inserted,
    batch_size: int,
    env,
    strategy: str,
    relabel_prob,
    recompute_termination: bool = True,
) -> Batch:
    """Sample ``batch_size`` transitions uniformly and relabel them (see module docstring).
    ``num_inserted`` counts the transitions of one lane (of every lane, which fill alike)."""
    if buffer.lanes:
        k_lane, k_rest = jax.random.split(key)
        lanes = jax.random.randint(k_lane, (batch_size,), 0, buffer.lanes)
    else:  # a single-env buffer draws no lane: its draws are the ones it always made
        k_rest, lanes = key, None
    k_slot, k_goal, k_mask = jax.random.split(k_rest, 3)
    filled = replay.size(buffer, num_inserted)
    slots = jax.random.randint(k_slot, (batch_size,), 0, jnp.maximum(filled, 1))
    tr = replay.gather(buffer, slots, lanes)
    goal = tr.desired_goal
    relabelled = jnp.zeros((batch_size,), bool)
    if strategy != "none":
        start, end = replay.episode_bounds(buffer, slots, num_inserted, env.max_steps, lanes)
        step = replay.absolute_step(buffer, slots, num_inserted)
        uniform = jax.random.uniform(k_goal, (batch_size,))
        source = goal_step(strategy, uniform, step, start, end) % buffer.capacity
        relabelled = jax.random.uniform(k_mask, (batch_size,)) < relabel_prob
        source_rows = buffer._at(buffer.rows, lanes, source)
        goal = jnp.where(relabelled[:, None], buffer.field(source_rows, "next_achieved_goal"), goal)
    reward = env.compute_reward(tr.next_achieved_goal, goal, tr.action, tr.next_observation)
    if recompute_termination:
        terminated = env.is_terminal(tr.next_achieved_goal, goal, tr.next_observation)
    else:
        terminated = tr.terminated
    # A relabelled goal has no adviser history: its synthetic error is the plain one.
    plain = tr.achieved_goal - goal
    next_plain = tr.next_achieved_goal - goal
    synthetic_error = jnp.where(relabelled[:, None], plain, tr.synthetic_error)
    next_synthetic_error = jnp.where(relabelled[:, None], next_plain, tr.next_synthetic_error)
    return Batch(
        observation=tr.observation,
        achieved_goal=tr.achieved_goal,
        desired_goal=goal,
        synthetic_error=synthetic_error,
        action=tr.action,
        reward=reward,
        next_observation=tr.next_observation,
        next_achieved_goal=tr.next_achieved_goal,
        next_synthetic_error=next_synthetic_error,
        terminated=terminated,
        relabelled=relabelled,
    )
