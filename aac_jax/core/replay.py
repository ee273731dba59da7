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

With several envs per run (``TrainConfig.num_envs``), the buffer has a leading *lane* axis, one
ring per env of ``capacity / lanes`` slots with its own episode bookkeeping, written all at
once at the shared step (still one ``dynamic_update_slice``); every function then takes the
lane of each transition it reads.  A buffer of one env has no lane axis (``lanes == 0``), so its
arithmetic is the single-env one, op for op.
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
    """() int32: absolute start step of the episode being collected (per lane: (lanes,))."""
    widths: tuple = struct.field(pytree_node=False, default=())
    """Width of each Transition field inside a row (static)."""
    lanes: int = struct.field(pytree_node=False, default=0)
    """Envs written side by side, each a ring of ``capacity`` slots (0: one env, no lane axis)."""

    @property
    def capacity(self) -> int:
        """Slots per ring (per lane)."""
        return self.episode_start.shape[-1]

    def _at(self, array, lane, slot):
        return array[slot] if self.lanes == 0 else array[lane, slot]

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


def init(capacity: int, example: Transition, lanes: int = 0) -> ReplayBuffer:
    """An empty buffer for transitions shaped like ``example`` (one unbatched transition):
    ``capacity`` slots in all, split into ``lanes`` rings of one env each when ``lanes > 0``."""
    widths = tuple(int(jnp.atleast_1d(jnp.asarray(x)).shape[-1]) for x in example)
    lead = () if lanes == 0 else (lanes,)
    per_ring = capacity if lanes == 0 else capacity // lanes
    return ReplayBuffer(
        rows=jnp.zeros(lead + (per_ring, sum(widths)), jnp.float32),
        widths=widths,
        episode_start=jnp.zeros(lead + (per_ring,), jnp.int32),
        episode_end=jnp.full(lead + (per_ring,), -1, jnp.int32),
        current_start=jnp.zeros(lead, jnp.int32),
        lanes=lanes,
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


def insert_lanes(buffer: ReplayBuffer, transitions: Transition, step, episode_done) -> ReplayBuffer:
    """Write one transition per lane (leading axis of ``transitions`` and ``episode_done``), taken at
    the lanes' shared absolute ``step``: one column of rows, and each lane's episode bookkeeping."""
    capacity = buffer.capacity
    slot = jnp.asarray(step, jnp.int32) % capacity
    packed = jax.vmap(_pack)(transitions)[:, None]
    rows = jax.lax.dynamic_update_slice_in_dim(buffer.rows, packed, slot, axis=1)
    column = jnp.broadcast_to(buffer.current_start[:, None], (buffer.lanes, 1))
    episode_start = jax.lax.dynamic_update_slice_in_dim(buffer.episode_start, column, slot, axis=1)
    lanes = jnp.arange(buffer.lanes)
    start_slot = buffer.current_start % capacity
    step = jnp.asarray(step, jnp.int32)
    old_end = buffer.episode_end[lanes, start_slot]
    episode_end = buffer.episode_end.at[lanes, start_slot].set(jnp.where(episode_done, step, old_end))
    current_start = jnp.where(episode_done, step + 1, buffer.current_start)
    return buffer.replace(rows=rows, episode_start=episode_start, episode_end=episode_end, current_start=current_start)


def size(buffer: ReplayBuffer, num_inserted) -> jax.Array:
    """How many slots hold transitions after ``num_inserted`` inserts."""
    return jnp.minimum(jnp.asarray(num_inserted, jnp.int32), buffer.capacity)


def absolute_step(buffer: ReplayBuffer, slot, num_inserted) -> jax.Array:
    """Absolute step of the transition held in ``slot`` (num_inserted >= 1)."""
    head = jnp.asarray(num_inserted, jnp.int32) - 1
    return head - (head % buffer.capacity - slot) % buffer.capacity


def episode_bounds(buffer: ReplayBuffer, slot, num_inserted, max_episode_steps: int, lane=None):
    """``(start, end)`` absolute steps of the episode of the transition in ``slot`` (of ``lane``).

    Both are clamped to what the buffer still holds; where the bookkeeping of a
    partly overwritten episode was lost, the episode is cut to the transition itself.
    """
    capacity = buffer.capacity
    head = jnp.asarray(num_inserted, jnp.int32) - 1
    step = absolute_step(buffer, slot, num_inserted)
    start = buffer._at(buffer.episode_start, lane, slot)
    stored_end = buffer._at(buffer.episode_end, lane, start % capacity)
    current = buffer.current_start if buffer.lanes == 0 else buffer.current_start[lane]
    running = start == current
    end = jnp.where(running, head, stored_end)
    valid = (end >= step) & (end <= head) & (end - start < max_episode_steps)
    end = jnp.where(valid, end, step)
    oldest = jnp.maximum(head - capacity + 1, 0)
    start = jnp.clip(start, oldest, step)
    return start, end


def gather(buffer: ReplayBuffer, slots, lanes=None) -> Transition:
    """The transitions at ``slots`` (of ``lanes``)."""
    rows = buffer._at(buffer.rows, lanes, slots)
    return Transition(*[buffer.field(rows, name) for name in Transition._fields])
