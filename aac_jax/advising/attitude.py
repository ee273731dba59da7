"""The attitude kind: a PI on the rotation group, for unit-quaternion goals: spec
:class:`AttitudeGains` (``attitude:kp,ki,sigma``), adviser :class:`AttitudeAdviser` (it shows
a goal: there is no Euclidean error)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.antiwindup import AntiWindupState
from aac_jax.advising.banded import BandedPI, banded_kind
from aac_jax.errors import BadInput

ATTITUDE = "attitude"
"""The kind tag of :class:`AttitudeGains`."""


class AttitudeGains(BandedPI):
    """A PI adviser on the rotation group, for unit-quaternion goals ``(w, x, y, z)``.

    The error rotation ``q_e = g_a * g_d^-1`` is taken the short way (``q`` and ``-q`` are one
    attitude: ``w >= 0``); its vector part ``v`` drives an anti-windup PI (the integral runs while
    ``|v| < sigma / 2`` and is bounded by ``sigma / 2``, half-angles as ``v`` is), and the goal shown is
    the rotation ``u = (sqrt(1 - |d|^2), d)``, ``d = -Kp v - Ki I``, applied to ``g_a``: a unit
    quaternion.  ``attitude:1,0,SIGMA`` shows the real goal.  Serialised as ``("attitude", kp, ki, sigma)``.
    """

    TAG = ATTITUDE
    FORM = "('attitude', kp, ki, sigma)"
    NAME = "attitude"
    GOAL_SIZE = 4


def quaternion_product(p: jax.Array, q: jax.Array) -> jax.Array:
    """The Hamilton product ``p q`` of quaternions ``(w, x, y, z)``."""
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    return jnp.concatenate([(pw * qw - pv @ qv)[None], pw * qv + qw * pv + jnp.cross(pv, qv)])


def quaternion_conjugate(q: jax.Array) -> jax.Array:
    """The inverse of a unit quaternion."""
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def rotation_matrix(quat: jax.Array) -> jax.Array:
    """Body-to-world rotation matrix of a unit quaternion (w, x, y, z), as MuJoCo's ``mju_quat2Mat``."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


@struct.dataclass
class AttitudeAdviser:
    """The PI on the rotation group of :class:`aac_jax.advising.specs.AttitudeGains`.

    It has no Euclidean error, so no ``apply``: it shows a goal.  Its integral has three entries,
    the vector part of the error rotation's.
    """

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
        """``(the unit quaternion shown as the goal, new state)`` for goals ``(w, x, y, z)``."""
        achieved, desired = jnp.asarray(achieved, jnp.float32), jnp.asarray(desired, jnp.float32)
        error = quaternion_product(achieved, quaternion_conjugate(desired))
        error = jnp.where(error[0] < 0, -error, error)  # the short way: q and -q are one attitude
        v = error[1:]
        bound = self.sigma / 2
        inside = jnp.linalg.norm(v) < bound
        integral = jnp.where(inside, jnp.clip(state.integral + v * dt, -bound, bound), state.integral)
        d = -(self.kp * v) - self.ki * integral
        # a rotation of vector part d: beyond a half-turn (|d| > 1) the largest one, along d
        norm = jnp.linalg.norm(d)
        d = jnp.where(norm > 1.0, d / jnp.maximum(norm, 1e-12), d)
        u = jnp.concatenate([jnp.sqrt(jnp.maximum(1.0 - d @ d, 0.0))[None], d])
        shown = quaternion_product(u, achieved)
        # of the two quaternions of the shown attitude, the one on the real goal's side: the
        # policy then sees the goal's own numbers where the adviser shows the goal itself
        shown = jnp.where(shown @ desired < 0, -shown, shown)
        return shown / jnp.linalg.norm(shown), AntiWindupState(integral=integral)


KIND = banded_kind(AttitudeGains, AttitudeAdviser)
