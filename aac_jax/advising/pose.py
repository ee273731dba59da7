"""The pose kind: a 7-D goal (position, then a unit quaternion) advised by an anti-windup PI on
the position and an attitude PI on the quaternion: spec :class:`PoseGains`
(``pose:kp,ki,sigma/kp,ki,sigma``), adviser :class:`PoseAdviser`."""

from __future__ import annotations

from typing import NamedTuple, Sequence

import jax
import jax.numpy as jnp
from flax import struct

from aac_jax.advising.antiwindup import ANTIWINDUP, AntiWindupAdviser, AntiWindupGains, AntiWindupState
from aac_jax.advising.attitude import AttitudeAdviser, AttitudeGains
from aac_jax.advising.kind import Kind, comma_parts, f32, numbers_of, value_text
from aac_jax.advising.pid import Gains
from aac_jax.advising.protocol import show_goal
from aac_jax.errors import BadInput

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

    TAG = POSE
    FORM = "('pose', kp, ki, sigma, kp_rot, ki_rot, sigma_rot)"
    ATTITUDE = AttitudeGains
    """The attitude kind of the quaternion part."""
    GOAL_SIZE = 7

    @classmethod
    def of(cls, value: Sequence):
        numbers = numbers_of(cls.TAG, value, 6, cls.FORM)
        if numbers[2] <= 0 or numbers[5] <= 0:
            raise BadInput(f"{cls.TAG} adviser needs both sigmas > 0, got {value_text(value)}")
        return cls(cls.TAG, *numbers)

    @property
    def position(self) -> AntiWindupGains:
        return AntiWindupGains(ANTIWINDUP, self.kp, self.ki, self.sigma)

    @property
    def attitude(self) -> AttitudeGains:
        return self.ATTITUDE(self.ATTITUDE.TAG, self.kp_rot, self.ki_rot, self.sigma_rot)

    @property
    def is_identity(self) -> bool:
        return self.position.is_identity and self.attitude.is_identity

    @property
    def label(self) -> str:
        if self.is_identity:
            return "none (1,0,0)"
        p, a = self.position, self.attitude
        return f"{self.TAG.replace('_', ' ')}({p.kp:g},{p.ki:g},sigma={p.sigma:g}/{a.kp:g},{a.ki:g},sigma={a.sigma:g})"

    @property
    def pid(self) -> Gains:
        """The position part's PI."""
        return self.position.pid

    def with_gains(self, kp, ki, kd, T):
        return self._replace(kp=kp, ki=ki)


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


def parser(spec_cls):
    """``rest`` of ``TAG:KP,KI,SIGMA/KP,KI,SIGMA`` -> the spec of ``spec_cls`` (a PoseGains class)."""
    form = f"{spec_cls.TAG}:kp,ki,sigma/kp,ki,sigma"

    def parse(rest: str):
        if rest.count("/") != 1:
            raise BadInput(f"a {spec_cls.TAG} adviser is '{form}', got {spec_cls.TAG + ':' + rest!r}")
        return spec_cls.of((spec_cls.TAG, *comma_parts(spec_cls.TAG, form, rest.replace("/", ","))))

    return parse


def format_pose(spec) -> str:
    numbers = [f"{v:g}" for v in spec[1:]]
    return f"{spec.TAG}:{','.join(numbers[:3])}/{','.join(numbers[3:])}"


def builder(attitude_adviser):
    """The adviser of a PoseGains spec, its quaternion part an ``attitude_adviser``."""
    return lambda spec: PoseAdviser(
        AntiWindupAdviser(*f32(*spec.position[1:])), attitude_adviser(*f32(*spec.attitude[1:]))
    )


def pose_kind(spec_class, attitude_adviser) -> Kind:
    """The :class:`Kind` of a PoseGains spec class, its quaternion part an ``attitude_adviser``."""
    return Kind(
        name=spec_class.TAG,
        spec=spec_class,
        form=f"{spec_class.TAG}:kp,ki,sigma/kp,ki,sigma",
        parse=parser(spec_class),
        format=format_pose,
        build=builder(attitude_adviser),
    )


KIND = pose_kind(PoseGains, AttitudeAdviser)
