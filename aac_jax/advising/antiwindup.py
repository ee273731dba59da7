"""The anti-windup kind: a PI whose integral runs only while the error is small (the authors'
2025 position adviser for pretrained policies): spec :class:`AntiWindupGains`
(``antiwindup:kp,ki,sigma``), adviser :class:`AntiWindupAdviser`."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.banded import BandedPI, banded_kind
from aac_jax.advising.pid import Gains
from aac_jax.errors import BadInput

ANTIWINDUP = "antiwindup"
"""The kind tag of :class:`AntiWindupGains`."""


class AntiWindupGains(BandedPI):
    """A PI adviser whose integral runs only while the error is small (the authors' 2025 position
    adviser for pretrained policies): per step, with ``e = g_d - g_a``::

        if |e| < sigma:  I <- clip(I + e dt, -sigma, sigma)
        eps = -Kp e - Ki I

    Far from the goal it is a P adviser (no windup while the policy is still travelling); near
    it, the bounded integral removes the steady-state error.  ``antiwindup:1,0,SIGMA`` is no
    adviser.  Serialised as ``("antiwindup", kp, ki, sigma)``; ``sigma`` is the error norm below
    which the integral runs, and its bound per dimension.
    """

    TAG = ANTIWINDUP
    FORM = "('antiwindup', kp, ki, sigma)"
    NAME = "antiwindup"

    @classmethod
    def from_gains(cls, gains: Gains) -> "AntiWindupGains":
        """A PI (``kd = 0``) as an anti-windup adviser that never stops integrating (sigma = inf)."""
        gains = Gains.of(gains)
        if gains.kd != 0:
            raise BadInput(f"{gains.label} has a derivative term; an antiwindup adviser has none")
        return cls(ANTIWINDUP, gains.kp, gains.ki, math.inf)


@struct.dataclass
class AntiWindupState:
    """The anti-windup adviser's memory: the bounded integral."""

    integral: jax.Array
    """Integral of the goal error while it was small, one entry per goal dimension."""


@struct.dataclass
class AntiWindupAdviser:
    """The PI of :class:`aac_jax.advising.specs.AntiWindupGains`: the integral runs only while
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


KIND = banded_kind(AntiWindupGains, AntiWindupAdviser)
