"""The authors' attitude kind, exactly as their 2025 code runs it: spec
:class:`AuthorsAttitudeGains` (``authors_attitude:kp,ki,sigma``), adviser
:class:`AuthorsAttitudeAdviser`.  It exists to reproduce their protocol, not to be used.

It differs from :mod:`~aac_jax.advising.attitude` (the sound one, whose spec and memory it
shares) in three ways, each theirs:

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

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.antiwindup import AntiWindupState
from aac_jax.advising.attitude import AttitudeAdviser, AttitudeGains, quaternion_conjugate, quaternion_product
from aac_jax.advising.banded import banded_kind

AUTHORS_ATTITUDE = "authors_attitude"
"""The kind tag of :class:`AuthorsAttitudeGains`."""


class AuthorsAttitudeGains(AttitudeGains):
    """The authors' quaternion PI (see the module docstring); serialised as
    ``("authors_attitude", kp, ki, sigma)``."""

    TAG = AUTHORS_ATTITUDE
    FORM = "('authors_attitude', kp, ki, sigma)"
    NAME = "authors' attitude"

    @property
    def is_identity(self) -> bool:
        return False  # even at kp 1, ki 0 it shows a wrong goal when the error's real part is negative

    @property
    def label(self) -> str:
        return f"{self.NAME}({self.kp:g},{self.ki:g},sigma={self.sigma:g})"


@struct.dataclass
class AuthorsAttitudeAdviser(AttitudeAdviser):
    """The PI of :class:`AuthorsAttitudeGains`, step for step as the authors' code (the memory and
    its checks are the sound adviser's)."""

    def show(self, state: AntiWindupState, achieved, desired, dt) -> tuple[jax.Array, AntiWindupState]:
        achieved, desired = jnp.asarray(achieved, jnp.float32), jnp.asarray(desired, jnp.float32)
        v = quaternion_product(achieved, quaternion_conjugate(desired))[1:]  # no short-way flip
        bound = self.sigma / 2
        inside = jnp.linalg.norm(v) < bound
        integral = jnp.where(inside, jnp.clip(state.integral + v * dt, -bound, bound), state.integral)
        d = -(self.kp * v) - self.ki * integral
        u = jnp.concatenate([jnp.sqrt(jnp.maximum(1.0 - d @ d, 0.0))[None], d])  # |d| unbounded
        return quaternion_product(u, achieved), AntiWindupState(integral=integral)


KIND = banded_kind(AuthorsAttitudeGains, AuthorsAttitudeAdviser)
