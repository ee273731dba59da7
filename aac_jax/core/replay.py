"""A fixed-shape replay ring that remembers its episodes, for HER under jit.

Transitions are written in time order at slot ``step % capacity``, packed as one
float32 row each, so a write is one row update and a minibatch one row gather
(rather than one per field: fewer kernels and fewer cache misses).  The write
index comes from the (unbatched) step counter, so a vmapped batch of runs shares
it and the write stays a ``dynamic_update_slice``.  Episode structure is kept in
two integer arrays:

* ``episode_start[slot]``: absolute step at which the slot's episode began;
* ``episode_end[start % capacity]``: absolute step of that episode's last
  transition, written when the episode ends (one small scatter per run).

A transition's episode is then ``[episode_start, end]`` with ``end`` the stored
end, or the latest step while the episode is still running.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct


class Transition(NamedTuple):
    """One environment step as stored in the buffer."""

    observation: jax.Array
    achieved_goal: jax.Array
    desired_goal: jax.Array
    synthetic_error: jax.Array
    action: jax.Array
    next_observation: jax.Array
    next_achieved_goal: jax.Array
    next_synthetic_error: jax.Array
    terminated: jax.Array


@struct.dataclass
class ReplayBuffer:
    """Ring storage plus episode bookkeeping; see the module docstring."""

    rows: jax.Array
    """(capacity, row_size) float32: one packed transition per slot."""
    episode_start: jax.Array
    """(capacity,) int32: absolute start step of each slot's episode."""
    episode_end: jax.Array
    """(capacity,) int32: indexed by ``start % capacity``, the episode's last step (-1 = unknown)."""
    current_start: jax.Array
    """() int32: absolute start step of the episode being collected."""
    widths: tuple = struct.field(pytree_node=False, default=())
    """Width of each Transition field inside a row (static)."""

    @property
    def capacity(self) -> int:
        return self.episode_start.shape[-1]

    def field(self, rows, name: str):
        """Field ``name`` of packed ``rows`` (..., row_size), in its own dtype and shape."""
        index = Transition._fields.index(name)
        start = sum(self.widths[:index])
        value = rows[..., start : start + self.widths[index]]
        if name == "terminated":
            return value[..., 0] > 0.5
        return value


def _pack(transition: Transition) -> jax.Array:
    parts = [jnp.atleast_1d(jnp.asarray(x, jnp.float32)) for x in transition]
    return jnp.concatenate(parts, axis=-1)


def init(capacity: int, example: Transition) -> ReplayBuffer:
    """An empty buffer for transitions shaped like ``example`` (one unbatched transition)."""
    widths = tuple(int(jnp.atleast_1d(jnp.asarray(x)).shape[-1]) for x in example)
    return ReplayBuffer(
        rows=jnp.zeros((capacity, sum(widths)), jnp.float32),
        widths=widths,
        episode_start=jnp.zeros((capacity,), jnp.int32),
        episode_end=jnp.full((capacity,), -1, jnp.int32),
        current_start=jnp.zeros((), jnp.int32),
    )


def insert(buffer: ReplayBuffer, transition: Transition, step, episode_done) -> ReplayBuffer:
    """Write the transition taken at absolute ``step``; ``episode_done`` closes its episode."""
    capacity = buffer.capacity
    slot = jnp.asarray(step, jnp.int32) % capacity
    rows = jax.lax.dynamic_update_index_in_dim(buffer.rows, _pack(transition), slot, 0)
    episode_start = jax.lax.dynamic_update_index_in_dim(buffer.episode_start, buffer.current_start, slot, 0)
    start_slot = buffer.current_start % capacity
    old_end = buffer.episode_end[start_slot]
    step = jnp.asarray(step, jnp.int32)
    episode_end = buffer.episode_end.at[start_slot].set(jnp.where(episode_done, step, old_end))
    current_start = jnp.where(episode_done, step + 1, buffer.current_start)
    return buffer.replace(rows=rows, episode_start=episode_start, episode_end=episode_end, current_start=current_start)


def size(buffer: ReplayBuffer, num_inserted) -> jax.Array:
    """How many slots hold transitions after ``num_inserted`` inserts."""
    return jnp.minimum(jnp.asarray(num_inserted, jnp.int32), buffer.capacity)


def absolute_step(buffer: ReplayBuffer, slot, num_inserted) -> jax.Array:
    """Absolute step of the transition held in ``slot`` (num_inserted >= 1)."""
    head = jnp.asarray(num_inserted, jnp.int32) - 1
    return head - (head % buffer.capacity - slot) % buffer.capacity


def episode_bounds(buffer: ReplayBuffer, slot, num_inserted, max_episode_steps: int):
    """``(start, end)`` absolute steps of the episode of the transition in ``slot``.

    Both are clamped to what the buffer still holds; where the bookkeeping of a
    partly overwritten episode was lost, the episode is cut to the transition itself.
    """
    capacity = buffer.capacity
    head = jnp.asarray(num_inserted, jnp.int32) - 1
    step = absolute_step(buffer, slot, num_inserted)
    start = buffer.episode_start[slot]
    stored_end = buffer.episode_end[start % capacity]
    running = start == buffer.current_start
    end = jnp.where(running, head, stored_end)
    valid = (end >= step) & (end <= head) & (end - start < max_episode_steps)
    end = jnp.where(valid, end, step)
    oldest = jnp.maximum(head - capacity + 1, 0)
    start = jnp.clip(start, oldest, step)
    return start, end


def gather(buffer: ReplayBuffer, slots) -> Transition:
    """The transitions at ``slots``."""
    rows = buffer.rows[slots]
    return Transition(*[buffer.field(rows, name) for name in Transition._fields])
