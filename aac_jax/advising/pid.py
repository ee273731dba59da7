"""The PID kind: the paper's adviser, spec ``Gains(kp, ki, kd, T=0.1)`` and its :class:`PIDAdviser`.

The discretisation is the authors' one, in this order per control step (docs/method.md,
the adviser)::

    I   += e * dt                 # forward Euler, current sample included
    D    = (e - f) / T            # f: first-order low-pass of e
    f   += (e - f) * dt / T
    eps  = -Kp*e - Ki*I - Kd*D

``PID(1, 0, 0)`` gives back ``-e`` exactly, which is the "no adviser" case.
Anti-windup (``integral_limit``) and an output limit are optional and off by
default, which is faithful to the authors' code.  A ``Gains`` is a NamedTuple, so it
hashes, compares and serialises to JSON as the plain 4-tuple it stands for.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Sequence, Union

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from aac_jax.advising.kind import FLOAT32_MAX, Kind, representable
from aac_jax.errors import BadInput

DEFAULT_T = 0.1
"""Filter constant of the derivative term when none is given (docs/method.md, the adviser)."""


class Gains(NamedTuple):
    """``(Kp, Ki, Kd, T)`` of one PID adviser."""

    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain."""
    kd: float
    """Derivative gain."""
    T: float = DEFAULT_T
    """Filter time constant of the derivative term (s), > 0."""

    @classmethod
    def of(cls, value: Union["Gains", Sequence[float]]) -> "Gains":
        """Gains from a 3- or 4-sequence of numbers (a tuple, a JSON list, a Gains)."""
        values = tuple(value)
        if len(values) not in (3, 4):
            raise BadInput(f"adviser gains are (kp, ki, kd) or (kp, ki, kd, T), got {value!r}")
        try:
            return cls(*(float(v) for v in values))
        except (TypeError, ValueError):
            raise BadInput(f"adviser gains must be numbers, got {value!r}") from None

    @classmethod
    def parse(cls, text: str) -> "Gains":
        """Parse ``"kp,ki,kd"`` or ``"kp,ki,kd,T"``, with a one-line error on bad input."""
        parts = [p.strip() for p in str(text).split(",")]
        if len(parts) not in (3, 4) or any(p == "" for p in parts):
            raise BadInput(f"adviser gains must be 'kp,ki,kd' or 'kp,ki,kd,T', got {text!r}")
        try:
            gains = cls(*(float(p) for p in parts))
        except ValueError:
            raise BadInput(f"adviser gains must be numbers, got {text!r}") from None
        if not all(representable(v) for v in gains):
            raise BadInput(f"adviser gains must be finite in float32 (at most {FLOAT32_MAX:.3g}), got {text!r}")
        if gains.T <= 0:
            raise BadInput(f"adviser filter constant T must be > 0, got {text!r}")
        return gains

    @property
    def is_identity(self) -> bool:
        """True for the "no adviser" gains (Kp=1, Ki=Kd=0, any T)."""
        return (float(self.kp), float(self.ki), float(self.kd)) == (1.0, 0.0, 0.0)

    @property
    def label(self) -> str:
        """How tables and legends name this adviser."""
        if self.is_identity:
            return "none (1,0,0)"
        return f"PID({self.kp:g},{self.ki:g},{self.kd:g},T={self.T:g})"

    @property
    def pid(self) -> "Gains":
        """The PID gains of this spec (itself): what Routh-Hurwitz and the gain columns read."""
        return self

    def with_gains(self, kp, ki, kd, T) -> "Gains":
        """The same kind of adviser with other PID gains (a tune grid point; leaves may be traced)."""
        return Gains(kp, ki, kd, T)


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
    bumpless: bool = struct.field(pytree_node=False, default=False)
    """Start the derivative's filter at the first error instead of zero, so the first step has no
    derivative kick (the paper's start, False, shows the goal g_a + 2.3 e at PID(1.3, 0.1, 0.1))."""

    def init(self, goal_dim: int) -> PIDState:
        """The zero state for a goal of ``goal_dim`` dimensions (a bumpless filter starts as NaN:
        "no error seen yet", replaced by the first error)."""
        zeros = jnp.zeros((goal_dim,), jnp.float32)
        return PIDState(integral=zeros, filtered=zeros + jnp.nan if self.bumpless else zeros)

    def apply(self, state: PIDState, e: jax.Array, dt) -> tuple[jax.Array, PIDState]:
        """One adviser step on goal error ``e = g_d - g_a``; returns ``(eps, new_state)``."""
        e = jnp.asarray(e, jnp.float32)
        integral = state.integral + e * dt
        if self.integral_limit is not None:
            integral = jnp.clip(integral, -self.integral_limit, self.integral_limit)
        previous = jnp.where(jnp.isnan(state.filtered), e, state.filtered) if self.bumpless else state.filtered
        derivative = (e - previous) / self.T
        filtered = previous + (e - previous) * dt / self.T
        eps = -(self.kp * e) - self.ki * integral - self.kd * derivative
        if self.output_limit is not None:
            eps = jnp.clip(eps, -self.output_limit, self.output_limit)
        return eps, PIDState(integral=integral, filtered=filtered)


def _check_finite_limit(name: str, limit) -> None:
    if limit is not None and not (isinstance(limit, (int, float)) and math.isfinite(limit) and limit > 0):
        raise BadInput(f"PID {name} must be a positive finite number or None, got {limit!r}")


def check_gains(kp, ki, kd, T=DEFAULT_T) -> None:
    """BadInput unless every gain is a number (or an array of them), finite, and ``T > 0``: NumPy
    only, so checking a config makes no JAX array.  Traced values are left alone."""
    for name, value in {"kp": kp, "ki": ki, "kd": kd, "T": T}.items():
        if _is_concrete(value):
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise BadInput(f"PID gain {name} must be a number, got {value!r}") from None
            if not np.all(np.isfinite(arr) & (np.abs(arr) <= FLOAT32_MAX)):
                raise BadInput(f"PID gain {name} must be finite in float32 (at most {FLOAT32_MAX:.3g}), got {value!r}")
            if name == "T" and np.any(arr <= 0):
                raise BadInput(f"PID filter constant T must be > 0, got {value!r}")


def PID(kp, ki, kd, T=0.1, integral_limit=None, output_limit=None, bumpless=False) -> "PIDAdviser":
    """Build a validated PID adviser with float32 leaves.

    Gains may be scalars or arrays of one shape (a batch of advisers).  A gain
    that is not finite, or a filter constant ``T <= 0``, raises ``BadInput``.
    """
    check_gains(kp, ki, kd, T)
    _check_finite_limit("integral_limit", integral_limit)
    _check_finite_limit("output_limit", output_limit)
    return PIDAdviser(
        kp=jnp.asarray(kp, jnp.float32),
        ki=jnp.asarray(ki, jnp.float32),
        kd=jnp.asarray(kd, jnp.float32),
        T=jnp.asarray(T, jnp.float32),
        integral_limit=integral_limit,
        output_limit=output_limit,
        bumpless=bool(bumpless),
    )


def _format(gains: Gains) -> str:
    return ",".join(f"{v:g}" for v in gains)


KIND = Kind(
    name="pid",
    spec=Gains,
    form="kp,ki,kd[,T]",
    parse=Gains.parse,
    format=_format,
    build=lambda spec: PID(*spec),
    check=lambda spec: check_gains(*spec),
)
