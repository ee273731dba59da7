"""The advisers of Adviser-Actor-Critic: the protocol, the PID, an adaptive PID, an anti-windup
PI, and PIs on the rotation group (attitude) and on a pose.

The adviser turns the goal error ``e = g_d - g_a`` into a synthetic error ``eps``
that replaces the ``g_a - g_d`` block of the actor's extended observation, so the
actor chases a "fake goal".  The discretisation is the authors' one, in this order
per control step (REFERENCE.md section 1)::

    I   += e * dt                 # forward Euler, current sample included
    D    = (e - f) / T            # f: first-order low-pass of e
    f   += (e - f) * dt / T
    eps  = -Kp*e - Ki*I - Kd*D

``PID(1, 0, 0)`` gives back ``-e`` exactly, which is the "no adviser" case.
Anti-windup (``integral_limit``) and an output limit are optional and off by
default, which is faithful to the authors' code.

:class:`AdaptivePIDAdviser` is a second implementation of the :class:`Adviser` protocol:
the same law with its integral gain adapted online (``aac_jax.advising.gains.AdaptiveGains``).
:class:`AntiWindupAdviser`, :class:`AttitudeAdviser` and :class:`PoseAdviser` are the advisers
the authors' 2025 code puts in front of pretrained Fetch and Shadow-Hand policies.  The
attitude and pose advisers act on goals that are not Euclidean (unit quaternions), so they
have no synthetic error: they ``show`` a goal.  :func:`show_goal` is the goal any adviser shows
(a Euclidean one shows ``g_a - eps``).  :func:`build` turns any adviser spec into its adviser.
"""

from __future__ import annotations

import math
from typing import Any, Optional, Protocol, runtime_checkable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from aac_jax.advising import gains as gains_lib
from aac_jax.errors import BadInput


@runtime_checkable
class Adviser(Protocol):
    """What the env step asks of an adviser; :class:`PIDAdviser` is one implementation.

    Both methods are pure.  An adviser is a pytree (a ``flax.struct.dataclass``) whose
    parameters are leaves, so a batch of advisers stacks and vmaps as PIDs do; its memory
    is any pytree, carried in ``State.adviser`` and started from ``init`` every episode.
    """

    def init(self, goal_dim: int) -> Any:
        """The memory at an episode start, for a goal of ``goal_dim`` dimensions."""
        ...

    def apply(self, state: Any, e: jax.Array, dt) -> tuple[jax.Array, Any]:
        """One step on the goal error ``e = g_d - g_a``: ``(synthetic error eps, new memory)``."""
        ...


@runtime_checkable
class GoalAdviser(Protocol):
    """An adviser for goals that are not Euclidean (unit quaternions): it shows a goal instead of
    returning a synthetic error.  :class:`AttitudeAdviser` and :class:`PoseAdviser` are two."""

    def init(self, goal_dim: int) -> Any:
        """The memory at an episode start."""
        ...

    def show(self, state: Any, achieved: jax.Array, desired: jax.Array, dt) -> tuple[jax.Array, Any]:
        """One step: ``(the goal shown to the policy, new memory)``."""
        ...


def is_adviser(value) -> bool:
    """An adviser of either protocol (not a spec)."""
    return isinstance(value, (Adviser, GoalAdviser))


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


def PID(kp, ki, kd, T=0.1, integral_limit=None, output_limit=None, bumpless=False) -> "PIDAdviser":
    """Build a validated PID adviser with float32 leaves.

    Gains may be scalars or arrays of one shape (a batch of advisers).  A gain
    that is not finite, or a filter constant ``T <= 0``, raises ``BadInput``.
    """
    values = {"kp": kp, "ki": ki, "kd": kd, "T": T}
    for name, value in values.items():
        if _is_concrete(value):
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                raise BadInput(f"PID gain {name} must be a number, got {value!r}") from None
            if not np.all(np.isfinite(arr)):
                raise BadInput(f"PID gain {name} must be finite, got {value!r}")
            if name == "T" and np.any(arr <= 0):
                raise BadInput(f"PID filter constant T must be > 0, got {value!r}")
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
    """A PID whose integral gain adapts online by the MIT rule (:class:`aac_jax.advising.gains.AdaptiveGains`).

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


def quaternion_product(p: jax.Array, q: jax.Array) -> jax.Array:
    """The Hamilton product ``p q`` of quaternions ``(w, x, y, z)``."""
    pw, pv, qw, qv = p[0], p[1:], q[0], q[1:]
    return jnp.concatenate([(pw * qw - pv @ qv)[None], pw * qv + qw * pv + jnp.cross(pv, qv)])


def quaternion_conjugate(q: jax.Array) -> jax.Array:
    """The inverse of a unit quaternion."""
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


@struct.dataclass
class AttitudeAdviser:
    """The PI on the rotation group of :class:`aac_jax.advising.gains.AttitudeGains`.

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


@struct.dataclass
class PoseState:
    """The pose adviser's memory: its position and attitude parts'."""

    position: AntiWindupState
    attitude: AntiWindupState


@struct.dataclass
class PoseAdviser:
    """An anti-windup PI on the position (entries 0-2) and an attitude PI on the quaternion
    (entries 3-6) of a 7-D goal."""

    position: AntiWindupAdviser
    attitude: AttitudeAdviser

    goal_size = 7

    def init(self, goal_dim: int) -> PoseState:
        if goal_dim != 7:
            raise BadInput(f"a pose adviser needs a 7-D goal (position, then a unit quaternion), got {goal_dim}")
        return PoseState(position=self.position.init(3), attitude=self.attitude.init(4))

    def show(self, state: PoseState, achieved, desired, dt) -> tuple[jax.Array, PoseState]:
        achieved, desired = jnp.asarray(achieved, jnp.float32), jnp.asarray(desired, jnp.float32)
        position, position_state = show_goal(self.position, state.position, achieved[:3], desired[:3], dt)
        attitude, attitude_state = self.attitude.show(state.attitude, achieved[3:], desired[3:], dt)
        return jnp.concatenate([position, attitude]), PoseState(position=position_state, attitude=attitude_state)


def show_goal(adviser, state, achieved, desired, dt):
    """``(the goal shown to the policy, new memory)``: an adviser's own ``show``, or for a
    Euclidean one (``apply``) the fake goal ``g_a - eps`` of its synthetic error."""
    if hasattr(adviser, "show"):
        return adviser.show(state, achieved, desired, dt)
    achieved = jnp.asarray(achieved, jnp.float32)
    eps, state = adviser.apply(state, jnp.asarray(desired, jnp.float32) - achieved, dt)
    return achieved - eps, state


def is_euclidean(adviser) -> bool:
    """True for advisers with a synthetic error (``apply``): all but the rotation-group kinds."""
    return hasattr(adviser, "apply")


def _f32(*values):
    return [jnp.asarray(v, jnp.float32) for v in values]


BUILDERS = {
    gains_lib.Gains: lambda spec: PID(*spec),
    gains_lib.AdaptiveGains: lambda spec: AdaptivePIDAdviser(*_f32(*spec[1:])),
    gains_lib.AntiWindupGains: lambda spec: AntiWindupAdviser(*_f32(*spec[1:])),
    gains_lib.AttitudeGains: lambda spec: AttitudeAdviser(*_f32(*spec[1:])),
    gains_lib.PoseGains: lambda spec: PoseAdviser(
        AntiWindupAdviser(*_f32(*spec.position[1:])), AttitudeAdviser(*_f32(*spec.attitude[1:]))
    ),
}
"""The adviser of each spec kind (the registry :func:`build` reads; a new kind adds a line)."""


def build(spec, kind: Optional[type] = None):
    """The adviser (a pytree) of an adviser spec (any kind of :mod:`aac_jax.advising.gains`, or its
    JSON list).  ``kind`` (a spec class with ``from_gains``) converts a PID spec to that kind's
    equivalent, so that advisers of mixed specs share one pytree and stack."""
    spec = gains_lib.spec_of(spec)
    if kind is not None and kind is not type(spec) and isinstance(spec, gains_lib.Gains):
        if not hasattr(kind, "from_gains"):
            raise BadInput(f"a PID cannot join {kind.__name__} advisers in one program")
        spec = kind.from_gains(spec)
    return BUILDERS[type(spec)](spec)


def common_kind(specs) -> type:
    """The one spec class that every adviser of ``specs`` can be built as (PIDs join any kind
    that can express them)."""
    kinds = {type(gains_lib.spec_of(s)) for s in specs} - {gains_lib.Gains}
    if len(kinds) > 1:
        names = ", ".join(sorted(k.__name__ for k in kinds))
        raise BadInput(f"one program takes PIDs and at most one other adviser kind, got {names}")
    return kinds.pop() if kinds else gains_lib.Gains


def build_all(specs) -> list:
    """Every spec built as their :func:`common_kind`, ready to :func:`stack`."""
    specs = list(specs)
    kind = common_kind(specs)
    return [build(s, kind) for s in specs]


def identity() -> PIDAdviser:
    """The "no adviser" PID: it returns ``-e`` exactly."""
    return PID(*gains_lib.IDENTITY)


def stack(advisers: list):
    """Stack advisers of one kind (see :func:`build_all`) along a new leading axis, for vmap."""
    if not advisers:
        raise BadInput("stack needs at least one adviser")
    if len({type(a) for a in advisers}) != 1:
        raise BadInput("stacked advisers must be of one kind (build them with build_all)")
    if (
        isinstance(advisers[0], PIDAdviser)
        and len({(p.integral_limit, p.output_limit, p.bumpless) for p in advisers}) != 1
    ):
        raise BadInput("stacked PIDs must share integral_limit, output_limit and bumpless")
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, jnp.float32) for x in xs]), *advisers)
