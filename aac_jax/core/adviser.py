"""The PID adviser of Adviser-Actor-Critic.

The adviser turns the goal error ``e = g_d - g_a`` into a synthetic error ``eps``
that replaces the ``g_a - g_d`` block of the actor's extended observation, so the
actor chases a "fake goal".  The discretisation is the authors' one, in this order
per control step (REFERENCE.md section 1)::

    I   += e * dt                 # forward Euler, current sample included
    D    = (e - f) / T            # f: first-order low-pass of e
    f   += (e - f) * dt / T
    eps  = -Kp*e - Ki*I - Kd*D

``PID(1, 0, 0)`` gives back ``-e`` exactly, which is the "no adviser" case.
Anti-windup (``integral_limit``) and an output limit are optional and off by
default, which is faithful to the authors' code.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Protocol, runtime_checkable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from aac_jax.core import gains as gains_lib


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


@struct.dataclass
class PIDState:
    """The adviser's memory for one episode; reset to zeros at every episode start."""

    integral: jax.Array
    """Running integral of the goal error, one entry per goal dimension."""
    filtered: jax.Array
    """Low-pass-filtered goal error used by the derivative term."""


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


@struct.dataclass
class PIDAdviser:
    """A PID adviser.  The gains are pytree leaves, so a batch of advisers vmaps.

    Build one with :func:`PID` (which validates); stack several with :func:`stack`
    to evaluate many advisers at once.  No validation happens here because JAX
    rebuilds this class with placeholder leaves while transforming it.
    """

    kp: jax.Array
    """Proportional gain."""
    ki: jax.Array
    """Integral gain."""
    kd: jax.Array
    """Derivative gain."""
    T: jax.Array = 0.1
    """Time constant of the derivative's low-pass filter, in seconds (> 0)."""
    integral_limit: Optional[float] = struct.field(pytree_node=False, default=None)
    """Clamp the integral to +-this value (anti-windup); None = off (faithful)."""
    output_limit: Optional[float] = struct.field(pytree_node=False, default=None)
    """Clip the synthetic error to +-this value; None = off (faithful)."""

    def init(self, goal_dim: int) -> PIDState:
        """The zero state for a goal of ``goal_dim`` dimensions."""
        zeros = jnp.zeros((goal_dim,), jnp.float32)
        return PIDState(integral=zeros, filtered=zeros)

    def apply(self, state: PIDState, e: jax.Array, dt) -> tuple[jax.Array, PIDState]:
        """One adviser step on goal error ``e = g_d - g_a``; returns ``(eps, new_state)``."""
        e = jnp.asarray(e, jnp.float32)
        integral = state.integral + e * dt
        if self.integral_limit is not None:
            integral = jnp.clip(integral, -self.integral_limit, self.integral_limit)
        derivative = (e - state.filtered) / self.T
        filtered = state.filtered + (e - state.filtered) * dt / self.T
        eps = -(self.kp * e) - self.ki * integral - self.kd * derivative
        if self.output_limit is not None:
            eps = jnp.clip(eps, -self.output_limit, self.output_limit)
        return eps, PIDState(integral=integral, filtered=filtered)

    def as_tuple(self) -> tuple[float, float, float, float]:
        """Concrete ``(kp, ki, kd, T)`` for printing and config files (unbatched PIDs only)."""
        return tuple(float(np.asarray(v)) for v in (self.kp, self.ki, self.kd, self.T))


def _check_finite_limit(name: str, limit) -> None:
    if limit is not None and not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
        raise ValueError(f"PID {name} must be a positive finite number or None, got {limit!r}")


def PID(kp, ki, kd, T=0.1, integral_limit=None, output_limit=None) -> "PIDAdviser":
    """Build a validated PID adviser with float32 leaves.

    Gains may be scalars or arrays of one shape (a batch of advisers).  A gain
    that is not finite, or a filter constant ``T <= 0``, raises ``ValueError``.
    """
    values = {"kp": kp, "ki": ki, "kd": kd, "T": T}
    for name, value in values.items():
        if _is_concrete(value):
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"PID gain {name} must be a number, got {value!r}") from None
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"PID gain {name} must be finite, got {value!r}")
            if name == "T" and np.any(arr <= 0):
                raise ValueError(f"PID filter constant T must be > 0, got {value!r}")
    _check_finite_limit("integral_limit", integral_limit)
    _check_finite_limit("output_limit", output_limit)
    return PIDAdviser(
        kp=jnp.asarray(kp, jnp.float32),
        ki=jnp.asarray(ki, jnp.float32),
        kd=jnp.asarray(kd, jnp.float32),
        T=jnp.asarray(T, jnp.float32),
        integral_limit=integral_limit,
        output_limit=output_limit,
    )


def identity() -> PIDAdviser:
    """The "no adviser" PID: it returns ``-e`` exactly."""
    return PID(*gains_lib.IDENTITY)


def stack(pids: list[PIDAdviser]) -> PIDAdviser:
    """Stack PIDs along a new leading axis so they can be vmapped over."""
    if not pids:
        raise ValueError("stack needs at least one PID")
    limits = {(p.integral_limit, p.output_limit) for p in pids}
    if len(limits) != 1:
        raise ValueError("stacked PIDs must share integral_limit and output_limit")
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, jnp.float32) for x in xs]), *pids)
