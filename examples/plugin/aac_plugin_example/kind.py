"""``leaky``: a PI adviser whose integral leaks, as an adviser kind of one's own.

Per control step, with goal error ``e``::

    I   <- I + (e - I / tau) dt
    eps  = -Kp e - Ki I

A finite ``tau`` forgets old errors (a bounded integral without a clamp); ``tau = inf`` is the
plain PI, which is how a PID with no derivative term joins a program of leaky advisers
(``from_gains``; a PID with a derivative term is refused, not dropped). Written ``leaky:kp,ki,tau``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.kind import Kind, f32, format_tagged, tagged
from aac_jax.advising.pid import Gains
from aac_jax.errors import BadInput

FORM = "leaky:kp,ki,tau"


class LeakyGains(NamedTuple):
    """``("leaky", kp, ki, tau)``."""

    kind: str
    kp: float
    ki: float
    tau: float

    @classmethod
    def of(cls, value) -> "LeakyGains":
        values = tuple(value)
        if len(values) != 4 or values[0] != "leaky":
            raise BadInput(f"a leaky adviser is {FORM}, got {list(values)}")
        try:
            kp, ki, tau = (float(v) for v in values[1:])
        except (TypeError, ValueError):
            raise BadInput(f"leaky adviser gains must be numbers, got {list(values)}") from None
        if not (math.isfinite(kp) and math.isfinite(ki) and tau > 0):  # tau may be inf: no leak
            raise BadInput(f"a leaky adviser needs finite kp, ki and tau > 0, got {list(values)}")
        return cls("leaky", kp, ki, tau)

    @classmethod
    def from_gains(cls, gains) -> "LeakyGains":
        gains = Gains.of(gains)
        if gains.kd != 0:
            raise BadInput(f"{gains.label} has a derivative term; a leaky adviser has none")
        return cls("leaky", gains.kp, gains.ki, math.inf)

    @property
    def is_identity(self) -> bool:
        return (float(self.kp), float(self.ki)) == (1.0, 0.0)

    @property
    def label(self) -> str:
        return "none (1,0,0)" if self.is_identity else f"leaky({self.kp:g},{self.ki:g},tau={self.tau:g})"

    @property
    def pid(self) -> Gains:
        return Gains(self.kp, self.ki, 0.0)

    def with_gains(self, kp, ki, kd, T):
        return self._replace(kp=kp, ki=ki)


@struct.dataclass
class LeakyState:
    integral: jax.Array


@struct.dataclass
class LeakyAdviser:
    kp: jax.Array
    ki: jax.Array
    tau: jax.Array

    def init(self, goal_dim: int) -> LeakyState:
        return LeakyState(jnp.zeros((goal_dim,), jnp.float32))

    def apply(self, state: LeakyState, e, dt):
        e = jnp.asarray(e, jnp.float32)
        integral = state.integral + (e - state.integral / self.tau) * dt
        return -(self.kp * e) - self.ki * integral, LeakyState(integral)


KIND = Kind(
    name="leaky",
    spec=LeakyGains,
    form=FORM,
    parse=tagged(LeakyGains, "leaky", FORM),
    format=format_tagged,
    build=lambda spec: LeakyAdviser(*f32(*spec[1:])),
)
