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


def _numbers(kind: str, values, count: int, form: str) -> tuple:
    """``count`` finite floats of a kind's serialised tuple ``(kind, *numbers)``, or BadInput naming ``form``."""
    values = tuple(values)
    if not values or values[0] != kind or len(values) != count + 1:
        raise BadInput(f"a {kind} adviser is {form}, got {value_text(values)}")
    try:
        numbers = tuple(float(v) for v in values[1:])
    except (TypeError, ValueError):
        raise BadInput(f"{kind} adviser gains must be numbers, got {value_text(values)}") from None
    if not all(math.isfinite(v) for v in numbers):
        raise BadInput(f"{kind} adviser gains must be finite, got {value_text(values)}")
    return numbers


def value_text(values) -> str:
    return repr(list(values))


ANTIWINDUP = "antiwindup"
"""The kind tag of :class:`AntiWindupGains`."""


class AntiWindupGains(NamedTuple):
    """A PI adviser whose integral runs only while the error is small (the authors' 2025 position
    adviser for pretrained policies): per step, with ``e = g_d - g_a``::

        if |e| < sigma:  I <- clip(I + e dt, -sigma, sigma)
        eps = -Kp e - Ki I

    Far from the goal it is a P adviser (no windup while the policy is still travelling); near
    it, the bounded integral removes the steady-state error.  ``antiwindup:1,0,SIGMA`` is no
    adviser.  Serialised as ``("antiwindup", kp, ki, sigma)``.
    """

    kind: str
    """Always ``"antiwindup"``."""
    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain."""
    sigma: float
    """Error norm below which the integral runs, and its bound per dimension (> 0)."""

    FORM = "('antiwindup', kp, ki, sigma)"

    @classmethod
    def of(cls, value: Sequence) -> "AntiWindupGains":
        kp, ki, sigma = _numbers(ANTIWINDUP, value, 3, cls.FORM)
        if sigma <= 0:
            raise BadInput(f"antiwindup adviser needs sigma > 0, got {value_text(value)}")
        return cls(ANTIWINDUP, kp, ki, sigma)

    @classmethod
    def from_gains(cls, gains: Gains) -> "AntiWindupGains":
        """A PI (``kd = 0``) as an anti-windup adviser that never stops integrating (sigma = inf)."""
        gains = Gains.of(gains)
        if gains.kd != 0:
            raise BadInput(f"{gains.label} has a derivative term; an antiwindup adviser has none")
        return cls(ANTIWINDUP, gains.kp, gains.ki, math.inf)

    @property
    def is_identity(self) -> bool:
        return (float(self.kp), float(self.ki)) == (1.0, 0.0)

    @property
    def label(self) -> str:
        if self.is_identity:
            return "none (1,0,0)"
        return f"antiwindup({self.kp:g},{self.ki:g},sigma={self.sigma:g})"

    @property
    def pid(self) -> Gains:
        """The PI inside the integrating region (what Routh-Hurwitz judges)."""
        return Gains(self.kp, self.ki, 0.0)

    def with_gains(self, kp, ki, kd, T) -> "AntiWindupGains":
        return self._replace(kp=kp, ki=ki)


ATTITUDE = "attitude"
"""The kind tag of :class:`AttitudeGains`."""


class AttitudeGains(NamedTuple):
    """A PI adviser on the rotation group, for unit-quaternion goals ``(w, x, y, z)``.

    The error rotation ``q_e = g_a * g_d^-1`` is taken the short way (``q`` and ``-q`` are one
    attitude: ``w >= 0``); its vector part ``v`` drives an anti-windup PI (the integral runs while
    ``|v| < sigma / 2`` and is bounded by ``sigma / 2``, half-angles as ``v`` is), and the goal shown is
    the rotation ``u = (sqrt(1 - |d|^2), d)``, ``d = -Kp v - Ki I``, applied to ``g_a``: a unit
    quaternion.  ``attitude:1,0,SIGMA`` shows the real goal.  Serialised as ``("attitude", kp, ki, sigma)``.
    """

    kind: str
    """Always ``"attitude"``."""
    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain."""
    sigma: float
    """Twice the error rotation's vector-part norm below which the integral runs (> 0)."""

    FORM = "('attitude', kp, ki, sigma)"
    GOAL_SIZE = 4

    @classmethod
    def of(cls, value: Sequence) -> "AttitudeGains":
        kp, ki, sigma = _numbers(ATTITUDE, value, 3, cls.FORM)
        if sigma <= 0:
            raise BadInput(f"attitude adviser needs sigma > 0, got {value_text(value)}")
        return cls(ATTITUDE, kp, ki, sigma)

    @property
    def is_identity(self) -> bool:
        return (float(self.kp), float(self.ki)) == (1.0, 0.0)

    @property
    def label(self) -> str:
        if self.is_identity:
            return "none (1,0,0)"
        return f"attitude({self.kp:g},{self.ki:g},sigma={self.sigma:g})"

    @property
    def pid(self) -> Gains:
        """The small-angle PI of the vector part."""
        return Gains(self.kp, self.ki, 0.0)

    def with_gains(self, kp, ki, kd, T) -> "AttitudeGains":
        return self._replace(kp=kp, ki=ki)


POSE = "pose"
"""The kind tag of :class:`PoseGains`."""


class PoseGains(NamedTuple):
    """A 7-D goal (position, then a unit quaternion): an :class:`AntiWindupGains` on the first
    three entries and an :class:`AttitudeGains` on the last four.  Serialised as
    ``("pose", kp, ki, sigma, kp_rot, ki_rot, sigma_rot)``; written ``pose:KP,KI,SIGMA/KP,KI,SIGMA``."""

    kind: str
    """Always ``"pose"``."""
    kp: float
    """Position proportional gain."""
    ki: float
    """Position integral gain."""
    sigma: float
    """Position anti-windup threshold (> 0)."""
    kp_rot: float
    """Attitude proportional gain."""
    ki_rot: float
    """Attitude integral gain."""
    sigma_rot: float
    """Attitude anti-windup threshold (> 0)."""

    FORM = "('pose', kp, ki, sigma, kp_rot, ki_rot, sigma_rot)"
    GOAL_SIZE = 7

    @classmethod
    def of(cls, value: Sequence) -> "PoseGains":
        numbers = _numbers(POSE, value, 6, cls.FORM)
        if numbers[2] <= 0 or numbers[5] <= 0:
            raise BadInput(f"pose adviser needs both sigmas > 0, got {value_text(value)}")
        return cls(POSE, *numbers)

    @property
    def position(self) -> AntiWindupGains:
        return AntiWindupGains(ANTIWINDUP, self.kp, self.ki, self.sigma)

    @property
    def attitude(self) -> AttitudeGains:
        return AttitudeGains(ATTITUDE, self.kp_rot, self.ki_rot, self.sigma_rot)

    @property
    def is_identity(self) -> bool:
        return self.position.is_identity and self.attitude.is_identity

    @property
    def label(self) -> str:
        if self.is_identity:
            return "none (1,0,0)"
        p, a = self.position, self.attitude
        return f"pose({p.kp:g},{p.ki:g},sigma={p.sigma:g}/{a.kp:g},{a.ki:g},sigma={a.sigma:g})"

    @property
    def pid(self) -> Gains:
        """The position part's PI."""
        return self.position.pid

    def with_gains(self, kp, ki, kd, T) -> "PoseGains":
        return self._replace(kp=kp, ki=ki)


AdviserSpec = Union[Gains, AdaptiveGains, AntiWindupGains, AttitudeGains, PoseGains]
"""What configs, sweep specs, CLIs and tables carry for one adviser."""

KINDS = {
    "pid": Gains,
    ADAPTIVE: AdaptiveGains,
    ANTIWINDUP: AntiWindupGains,
    ATTITUDE: AttitudeGains,
    POSE: PoseGains,
}
"""Adviser kinds by name: every kind but the PID serialises as ``(name, *numbers)``."""

SPEC_TYPES = tuple(KINDS.values())

SPEC_FORMS = {
    ADAPTIVE: "adaptive:kp,ki,kd[,T[,rate[,ki_max]]]",
    ANTIWINDUP: "antiwindup:kp,ki,sigma",
    ATTITUDE: "attitude:kp,ki,sigma",
    POSE: "pose:kp,ki,sigma/kp,ki,sigma",
}
"""How each kind is written on a command line."""


def spec_of(value) -> AdviserSpec:
    """The adviser spec of a value: a spec, a 3- or 4-sequence of numbers (PID gains), or a
    sequence that starts with its kind (``["adaptive", kp, ki, kd, ...]``, as JSON saves it)."""
    if isinstance(value, SPEC_TYPES):
        return value
    values = tuple(value)
    if values and isinstance(values[0], str):
        kind = KINDS.get(values[0])
        if kind is None or kind is Gains:
            raise BadInput(f"unknown adviser kind {values[0]!r}; known: {', '.join(KINDS)}")
        return kind.of(values)
    return Gains.of(values)


def parse_spec(text: str) -> AdviserSpec:
    """Parse ``"kp,ki,kd[,T]"`` (a PID) or ``"KIND:numbers"``: ``adaptive:kp,ki,kd[,T[,rate[,ki_max]]]``,
    ``antiwindup:kp,ki,sigma``, ``attitude:kp,ki,sigma`` or ``pose:kp,ki,sigma/kp,ki,sigma``."""
    text = str(text).strip()
    kind, sep, rest = text.partition(":")
    if not sep:
        return Gains.parse(text)
    kind = kind.strip()
    if kind not in KINDS or kind == "pid":
        known = ", ".join(k for k in KINDS if k != "pid")
        raise BadInput(f"unknown adviser kind {kind!r} in {text!r}; known: pid (no prefix), {known}")
    parts = (
        [p.strip() for p in rest.replace("/", ",").split(",")] if kind == POSE else [p.strip() for p in rest.split(",")]
    )
    if kind == POSE and rest.count("/") != 1:
        raise BadInput(f"a pose adviser is 'pose:kp,ki,sigma/kp,ki,sigma', got {text!r}")
    if any(p == "" for p in parts):
        raise BadInput(f"adviser gains must be '{SPEC_FORMS[kind]}', got {text!r}")
    return KINDS[kind].of((kind, *parts))


def format_spec(spec) -> str:
    """The text :func:`parse_spec` reads back."""
    spec = spec_of(spec)
    if isinstance(spec, Gains):
        return ",".join(f"{v:g}" for v in spec)
    numbers = [f"{v:g}" for v in spec[1:]]
    if isinstance(spec, PoseGains):
        return f"{POSE}:{','.join(numbers[:3])}/{','.join(numbers[3:])}"
    return f"{spec[0]}:{','.join(numbers)}"


def label_of(text: str) -> str:
    """The label of an adviser given as the text :func:`format_spec` writes."""
    return spec_of(parse_spec(text)).label


IDENTITY = Gains(1.0, 0.0, 0.0)
"""The "no adviser" gains: the synthetic error is ``-e`` exactly."""

PAPER_EVAL = Gains(1.3, 0.1, 0.1)
"""The paper's evaluation adviser (Section 5)."""
