"""The two adviser protocols: a Euclidean adviser returns a synthetic error, a goal adviser shows a goal.

The adviser turns the goal error ``e = g_d - g_a`` into a synthetic error ``eps``
that replaces the ``g_a - g_d`` block of the actor's extended observation, so the
actor chases a "fake goal".  The attitude and pose advisers act on goals that are not
Euclidean (unit quaternions), so they have no synthetic error: they ``show`` a goal.
:func:`show_goal` is the goal any adviser shows (a Euclidean one shows ``g_a - eps``).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import jax
import jax.numpy as jnp


@runtime_checkable
class Adviser(Protocol):
    """What the env step asks of an adviser; :class:`PIDAdviser` is one implementation.

    Both methods are pure.  An adviser is a pytree (a ``flax.struct.dataclass``) whose
    parameters are leaves, so a batch of advisers stacks and vmaps as PIDs do; its memory
    is any pytree, carried in ``State.adviser`` and started from ``init`` every episode.
    """

    def init(self, goal_dim: int) -> Any:
        """The memory at an episode start, for a goal of ``goal_dim`` dimensions."""
        ...

    def apply(self, state: Any, e: jax.Array, dt) -> tuple[jax.Array, Any]:
        """One step on the goal error ``e = g_d - g_a``: ``(synthetic error eps, new memory)``."""
        ...


@runtime_checkable
class GoalAdviser(Protocol):
    """An adviser for goals that are not Euclidean (unit quaternions): it shows a goal instead of
    returning a synthetic error.  :class:`AttitudeAdviser` and :class:`PoseAdviser` are two."""

    def init(self, goal_dim: int) -> Any:
        """The memory at an episode start."""
        ...

    def show(self, state: Any, achieved: jax.Array, desired: jax.Array, dt) -> tuple[jax.Array, Any]:
        """One step: ``(the goal shown to the policy, new memory)``."""
        ...


def is_adviser(value) -> bool:
    """An adviser of either protocol (not a spec)."""
    return isinstance(value, (Adviser, GoalAdviser))


def show_goal(adviser, state, achieved, desired, dt):
    """``(the goal shown to the policy, new memory)``: an adviser's own ``show``, or for a
    Euclidean one (``apply``) the fake goal ``g_a - eps`` of its synthetic error."""
    if hasattr(adviser, "show"):
        return adviser.show(state, achieved, desired, dt)
    achieved = jnp.asarray(achieved, jnp.float32)
    eps, state = adviser.apply(state, jnp.asarray(desired, jnp.float32) - achieved, dt)
    return achieved - eps, state


def is_euclidean(adviser) -> bool:
    """True for advisers with a synthetic error (``apply``): all but the rotation-group kinds."""
    return hasattr(adviser, "apply")
