"""Adviser specs: PID gains as one type, ``Gains(kp, ki, kd, T=0.1)``, and the other adviser kinds.

Gains travel through configs, sweep specs, CLIs, result tables and figures.  This is where
they are parsed, completed to four values, labelled, and recognised as the identity adviser
(``Kp=1, Ki=Kd=0``: the synthetic error is ``-e``, i.e. no adviser).  A ``Gains`` is a
NamedTuple, so it hashes, compares and serialises to JSON as the plain 4-tuple it stands for.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Union

from aac_jax.errors import BadInput

DEFAULT_T = 0.1
"""Filter constant of the derivative term when none is given (REFERENCE.md, the adviser)."""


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
        if not all(math.isfinite(v) for v in gains):
            raise BadInput(f"adviser gains must be finite, got {text!r}")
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


AdviserSpec = Union[Gains, AdaptiveGains]
"""What configs, sweep specs, CLIs and tables carry for one adviser."""

KINDS = {"pid": Gains, ADAPTIVE: AdaptiveGains}
"""Adviser kinds by name."""


def spec_of(value) -> AdviserSpec:
    """The adviser spec of a value: a spec, a 3- or 4-sequence of numbers (PID gains), or a
    sequence that starts with its kind (``["adaptive", kp, ki, kd, ...]``, as JSON saves it)."""
    if isinstance(value, (Gains, AdaptiveGains)):
        return value
    values = tuple(value)
    if values and isinstance(values[0], str):
        if values[0] == ADAPTIVE:
            return AdaptiveGains.of(values)
        raise BadInput(f"unknown adviser kind {values[0]!r}; known: {', '.join(KINDS)}")
    return Gains.of(values)


def parse_spec(text: str) -> AdviserSpec:
    """Parse ``"kp,ki,kd[,T]"`` (a PID) or ``"adaptive:kp,ki,kd[,T[,rate[,ki_max]]]"``."""
    text = str(text).strip()
    kind, sep, rest = text.partition(":")
    if not sep:
        return Gains.parse(text)
    if kind.strip() != ADAPTIVE:
        raise BadInput(f"unknown adviser kind {kind.strip()!r} in {text!r}; known: pid (no prefix), {ADAPTIVE}")
    parts = [p.strip() for p in rest.split(",")]
    if any(p == "" for p in parts):
        raise BadInput(f"adviser gains must be 'adaptive:kp,ki,kd[,T[,rate[,ki_max]]]', got {text!r}")
    return AdaptiveGains.of((ADAPTIVE, *parts))


def format_spec(spec) -> str:
    """The text :func:`parse_spec` reads back."""
    spec = spec_of(spec)
    numbers = ",".join(f"{v:g}" for v in (spec[1:] if isinstance(spec, AdaptiveGains) else spec))
    return f"{ADAPTIVE}:{numbers}" if isinstance(spec, AdaptiveGains) else numbers


IDENTITY = Gains(1.0, 0.0, 0.0)
"""The "no adviser" gains: the synthetic error is ``-e`` exactly."""

PAPER_EVAL = Gains(1.3, 0.1, 0.1)
"""The paper's evaluation adviser (Section 5)."""
