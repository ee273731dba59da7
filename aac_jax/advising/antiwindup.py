"""The anti-windup kind: a PI whose integral runs only while the error is small (the authors'
2025 position adviser for pretrained policies): spec :class:`AntiWindupGains`
(``antiwindup:kp,ki,sigma``), adviser :class:`AntiWindupAdviser`."""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.kind import Kind, f32, format_tagged, numbers_of, tagged, value_text
from aac_jax.advising.pid import Gains
from aac_jax.errors import BadInput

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
        kp, ki, sigma = numbers_of(ANTIWINDUP, value, 3, cls.FORM)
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


@struct.dataclass
class AntiWindupState:
    """The anti-windup adviser's memory: the bounded integral."""

    integral: jax.Array
    """Integral of the goal error while it was small, one entry per goal dimension."""


@struct.dataclass
class AntiWindupAdviser:
    """The PI of :class:`aac_jax.advising.gains.AntiWindupGains`: the integral runs only while
    ``|e| < sigma`` (the norm over the goal's dimensions) and stays within ``+-sigma``."""

    kp: jax.Array
    """Proportional gain."""
    ki: jax.Array
    """Integral gain."""
    sigma: jax.Array
    """Integrating region and integral bound."""

    def init(self, goal_dim: int) -> AntiWindupState:
        return AntiWindupState(integral=jnp.zeros((goal_dim,), jnp.float32))

    def apply(self, state: AntiWindupState, e: jax.Array, dt) -> tuple[jax.Array, AntiWindupState]:
        """One step on the goal error ``e = g_d - g_a``; returns ``(eps, new_state)``."""
        e = jnp.asarray(e, jnp.float32)
        inside = jnp.linalg.norm(e) < self.sigma
        integral = jnp.where(inside, jnp.clip(state.integral + e * dt, -self.sigma, self.sigma), state.integral)
        return -(self.kp * e) - self.ki * integral, AntiWindupState(integral=integral)


KIND = Kind(
    name=ANTIWINDUP,
    spec=AntiWindupGains,
    form="antiwindup:kp,ki,sigma",
    parse=tagged(AntiWindupGains, ANTIWINDUP, "antiwindup:kp,ki,sigma"),
    format=format_tagged,
    build=lambda spec: AntiWindupAdviser(*f32(*spec[1:])),
)
