"""The authors' attitude kind, exactly as their 2025 code runs it: spec
:class:`AuthorsAttitudeGains` (``authors_attitude:kp,ki,sigma``), adviser
:class:`AuthorsAttitudeAdviser`.  It exists to reproduce their protocol, not to be used.

It differs from :mod:`~aac_jax.advising.attitude` (the sound one) in three ways, each theirs:

* the error rotation ``q_e = g_a g_d^-1`` is not taken the short way: when its real part is
  negative (``q_e`` and ``-q_e`` are one attitude), its vector part points the long way round;
* the goal shown is ``(sqrt(max(1 - |d|^2, 0)), d) g_a`` whatever ``|d|``: past ``|d| = 1`` it is
  no unit quaternion;
* it is neither normalised nor put on the real goal's side of the sphere.

So their "no adviser" (``kp = 1, ki = 0``) is not one: whenever ``q_e``'s real part is negative it
shows a goal ``(|w|, -v) g_a``, a rotation other than the real goal's.  Hence
``is_identity`` is False for every gain.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.antiwindup import AntiWindupState
from aac_jax.advising.attitude import quaternion_conjugate, quaternion_product
from aac_jax.advising.kind import Kind, f32, format_tagged, numbers_of, tagged, value_text
from aac_jax.advising.pid import Gains
from aac_jax.errors import BadInput

AUTHORS_ATTITUDE = "authors_attitude"
"""The kind tag of :class:`AuthorsAttitudeGains`."""


class AuthorsAttitudeGains(NamedTuple):
    """The authors' quaternion PI (see the module docstring); serialised as
    ``("authors_attitude", kp, ki, sigma)``."""

    kind: str
    """Always ``"authors_attitude"``."""
    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain."""
    sigma: float
    """Twice the vector-part norm below which the integral runs, and twice its bound (> 0)."""

    FORM = "('authors_attitude', kp, ki, sigma)"
    GOAL_SIZE = 4

    @classmethod
    def of(cls, value: Sequence) -> "AuthorsAttitudeGains":
        kp, ki, sigma = numbers_of(AUTHORS_ATTITUDE, value, 3, cls.FORM)
        if sigma <= 0:
            raise BadInput(f"authors_attitude adviser needs sigma > 0, got {value_text(value)}")
        return cls(AUTHORS_ATTITUDE, kp, ki, sigma)

    @property
    def is_identity(self) -> bool:
        return False  # even at kp 1, ki 0 it shows a wrong goal when the error's real part is negative

    @property
    def label(self) -> str:
        return f"authors' attitude({self.kp:g},{self.ki:g},sigma={self.sigma:g})"

    @property
    def pid(self) -> Gains:
        """The small-angle PI of the vector part."""
        return Gains(self.kp, self.ki, 0.0)

    def with_gains(self, kp, ki, kd, T) -> "AuthorsAttitudeGains":
        return self._replace(kp=kp, ki=ki)


@struct.dataclass
class AuthorsAttitudeAdviser:
    """The PI of :class:`AuthorsAttitudeGains`, step for step as the authors' code."""

    kp: jax.Array
    """Proportional gain."""
    ki: jax.Array
    """Integral gain."""
    sigma: jax.Array
    """Twice the vector-part norm below which the integral runs (and twice its bound)."""

    goal_size = 4

    def init(self, goal_dim: int) -> AntiWindupState:
        if goal_dim != 4:
            raise BadInput(f"an attitude adviser needs a unit-quaternion goal (4 entries), got a goal of {goal_dim}")
        return AntiWindupState(integral=jnp.zeros((3,), jnp.float32))

    def show(self, state: AntiWindupState, achieved, desired, dt) -> tuple[jax.Array, AntiWindupState]:
        achieved, desired = jnp.asarray(achieved, jnp.float32), jnp.asarray(desired, jnp.float32)
        v = quaternion_product(achieved, quaternion_conjugate(desired))[1:]  # no short-way flip
        bound = self.sigma / 2
        inside = jnp.linalg.norm(v) < bound
        integral = jnp.where(inside, jnp.clip(state.integral + v * dt, -bound, bound), state.integral)
        d = -(self.kp * v) - self.ki * integral
        u = jnp.concatenate([jnp.sqrt(jnp.maximum(1.0 - d @ d, 0.0))[None], d])  # |d| unbounded
        return quaternion_product(u, achieved), AntiWindupState(integral=integral)


KIND = Kind(
    name=AUTHORS_ATTITUDE,
    spec=AuthorsAttitudeGains,
    form="authors_attitude:kp,ki,sigma",
    parse=tagged(AuthorsAttitudeGains, AUTHORS_ATTITUDE, "authors_attitude:kp,ki,sigma"),
    format=format_tagged,
    build=lambda spec: AuthorsAttitudeAdviser(*f32(*spec[1:])),
)
