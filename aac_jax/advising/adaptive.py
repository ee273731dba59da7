"""The adaptive kind: a PID whose integral gain follows the MIT rule online.

Its spec is :class:`AdaptiveGains` (``adaptive:kp,ki,kd[,T[,rate[,ki_max]]]``), its adviser
:class:`AdaptivePIDAdviser`.  The whole kind is this module: adding a kind like it means a
module like this one and its line in :mod:`aac_jax.advising.registry`.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.kind import Kind, f32, format_tagged, tagged
from aac_jax.advising.pid import DEFAULT_T, Gains
from aac_jax.errors import BadInput

ADAPTIVE = "adaptive"
"""The kind tag of :class:`AdaptiveGains`, first in its tuple (and so in its JSON list)."""


class AdaptiveGains(NamedTuple):
    """An adaptive-integral adviser: a PID whose integral gain follows the MIT rule online.

    Per goal dimension, every step, after the integral ``I`` is updated::

        Ki <- clip(Ki + rate * e * I * dt, 0, ki_max)

    the gradient step on ``e**2 / 2`` when the actor follows the fake goal (the fake goal moves
    by ``I`` per unit of ``Ki``): an error that persists with the sign of its integral raises
    ``Ki``, one that overshoots (``e`` and ``I`` of opposite signs) lowers it.  ``rate = 0`` is the
    fixed PID ``(kp, ki, kd, T)``.  Serialised, the tuple starts with its kind, ``"adaptive"``.
    """

    kind: str
    """Always ``"adaptive"``."""
    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain at the episode start (adapted from there)."""
    kd: float
    """Derivative gain."""
    T: float = DEFAULT_T
    """Filter time constant of the derivative term (s), > 0."""
    rate: float = 1.0
    """Adaptation rate of the integral gain (1 / (error^2 s^2)), >= 0."""
    ki_max: float = 2.0
    """Upper bound of the adapted integral gain, > 0 (the lower bound is 0)."""

    @classmethod
    def of(cls, value: Sequence) -> "AdaptiveGains":
        """From ``("adaptive", kp, ki, kd[, T[, rate[, ki_max]]])`` (a tuple or a JSON list), validated."""
        values = tuple(value)
        if not values or values[0] != ADAPTIVE or not 4 <= len(values) <= 7:
            raise BadInput(f"an adaptive adviser is ('adaptive', kp, ki, kd[, T[, rate[, ki_max]]]), got {value!r}")
        try:
            spec = cls(ADAPTIVE, *(float(v) for v in values[1:]))
        except (TypeError, ValueError):
            raise BadInput(f"adaptive adviser gains must be numbers, got {value!r}") from None
        if not all(math.isfinite(v) for v in spec[1:]):
            raise BadInput(f"adaptive adviser gains must be finite, got {value!r}")
        if spec.T <= 0 or spec.rate < 0 or spec.ki_max <= 0:
            raise BadInput(f"adaptive adviser needs T > 0, rate >= 0 and ki_max > 0, got {value!r}")
        return spec

    @classmethod
    def from_gains(cls, gains: Gains) -> "AdaptiveGains":
        """The fixed PID ``gains`` as an adaptive adviser that does not adapt (rate 0)."""
        return cls(ADAPTIVE, *Gains.of(gains), rate=0.0, ki_max=max(2.0, float(gains[1])))

    @property
    def is_identity(self) -> bool:
        """True for the "no adviser" law: Kp=1, Ki=Kd=0 and no adaptation."""
        return self.rate == 0.0 and self.pid.is_identity

    @property
    def label(self) -> str:
        """How tables and legends name this adviser."""
        if self.rate == 0.0:
            return self.pid.label
        return f"adaptive({self.kp:g},{self.ki:g},{self.kd:g},T={self.T:g},rate={self.rate:g},max={self.ki_max:g})"

    @property
    def pid(self) -> Gains:
        """The starting PID gains (what Routh-Hurwitz judges and the gain columns show)."""
        return Gains(self.kp, self.ki, self.kd, self.T)

    def with_gains(self, kp, ki, kd, T) -> "AdaptiveGains":
        """The same adaptation with other starting gains (a tune grid point)."""
        return self._replace(kp=kp, ki=ki, kd=kd, T=T)


@struct.dataclass
class AdaptivePIDState:
    """The adaptive adviser's memory: the PID's, plus the integral gain adapted so far."""

    integral: jax.Array
    """Running integral of the goal error, one entry per goal dimension."""
    filtered: jax.Array
    """Low-pass-filtered goal error used by the derivative term."""
    ki: jax.Array
    """The adapted integral gain, one per goal dimension (the spec's ``ki`` at reset)."""


@struct.dataclass
class AdaptivePIDAdviser:
    """A PID whose integral gain adapts online by the MIT rule (:class:`AdaptiveGains`).

    The PID part is the authors' discretisation, step for step; after the integral update,
    ``Ki <- clip(Ki + rate * e * I * dt, 0, ki_max)`` per goal dimension, and the new ``Ki``
    weighs this step's integral.  With ``rate = 0`` it is the fixed PID.
    """

    kp: jax.Array
    """Proportional gain."""
    ki: jax.Array
    """Integral gain at the episode start."""
    kd: jax.Array
    """Derivative gain."""
    T: jax.Array
    """Time constant of the derivative's low-pass filter, in seconds (> 0)."""
    rate: jax.Array
    """Adaptation rate of the integral gain (>= 0; 0 = a fixed PID)."""
    ki_max: jax.Array
    """Upper bound of the adapted integral gain."""

    def init(self, goal_dim: int) -> AdaptivePIDState:
        """Zero integral and filter, the starting ``ki`` in every goal dimension."""
        zeros = jnp.zeros((goal_dim,), jnp.float32)
        return AdaptivePIDState(integral=zeros, filtered=zeros, ki=zeros + self.ki)

    def apply(self, state: AdaptivePIDState, e: jax.Array, dt) -> tuple[jax.Array, AdaptivePIDState]:
        """One step on the goal error ``e = g_d - g_a``; returns ``(eps, new_state)``."""
        e = jnp.asarray(e, jnp.float32)
        integral = state.integral + e * dt
        derivative = (e - state.filtered) / self.T
        filtered = state.filtered + (e - state.filtered) * dt / self.T
        adapted = jnp.clip(state.ki + self.rate * e * integral * dt, 0.0, self.ki_max)
        ki = jnp.where(self.rate > 0, adapted, state.ki)
        eps = -(self.kp * e) - ki * integral - self.kd * derivative
        return eps, AdaptivePIDState(integral=integral, filtered=filtered, ki=ki)


FORM = "adaptive:kp,ki,kd[,T[,rate[,ki_max]]]"
KIND = Kind(
    name=ADAPTIVE,
    spec=AdaptiveGains,
    form=FORM,
    parse=tagged(AdaptiveGains, ADAPTIVE, FORM),
    format=format_tagged,
    build=lambda spec: AdaptivePIDAdviser(*f32(*spec[1:])),
)
