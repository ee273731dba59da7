"""The authors' pose kind, as their 2025 code runs it on a 7-D goal: their position PI (the same
law as :mod:`~aac_jax.advising.antiwindup`) on the first three entries and their attitude PI
(:mod:`~aac_jax.advising.authors_attitude`, not the sound one) on the quaternion: spec
:class:`AuthorsPoseGains` (``authors_pose:kp,ki,sigma/kp,ki,sigma``); the adviser is a
:class:`~aac_jax.advising.pose.PoseAdviser` whose attitude part is theirs.  For reproducing
their protocol only."""

from __future__ import annotations

from typing import NamedTuple, Sequence

from aac_jax.advising.antiwindup import ANTIWINDUP, AntiWindupAdviser, AntiWindupGains
from aac_jax.advising.authors_attitude import AUTHORS_ATTITUDE, AuthorsAttitudeAdviser, AuthorsAttitudeGains
from aac_jax.advising.kind import Kind, comma_parts, f32, numbers_of, value_text
from aac_jax.advising.pid import Gains
from aac_jax.advising.pose import PoseAdviser
from aac_jax.errors import BadInput

AUTHORS_POSE = "authors_pose"
"""The kind tag of :class:`AuthorsPoseGains`."""
FORM = "authors_pose:kp,ki,sigma/kp,ki,sigma"


class AuthorsPoseGains(NamedTuple):
    """Position and attitude gains of the authors' 7-D adviser; serialised as
    ``("authors_pose", kp, ki, sigma, kp_rot, ki_rot, sigma_rot)``."""

    kind: str
    """Always ``"authors_pose"``."""
    kp: float
    """Position proportional gain."""
    ki: float
    """Position integral gain."""
    sigma: float
    """Position anti-windup threshold (> 0; theirs was 0 at ki = 0, where it acts on nothing)."""
    kp_rot: float
    """Attitude proportional gain."""
    ki_rot: float
    """Attitude integral gain."""
    sigma_rot: float
    """Attitude anti-windup threshold (> 0)."""

    FORM = "('authors_pose', kp, ki, sigma, kp_rot, ki_rot, sigma_rot)"
    GOAL_SIZE = 7

    @classmethod
    def of(cls, value: Sequence) -> "AuthorsPoseGains":
        numbers = numbers_of(AUTHORS_POSE, value, 6, cls.FORM)
        if numbers[2] <= 0 or numbers[5] <= 0:
            raise BadInput(f"authors_pose adviser needs both sigmas > 0, got {value_text(value)}")
        return cls(AUTHORS_POSE, *numbers)

    @property
    def position(self) -> AntiWindupGains:
        return AntiWindupGains(ANTIWINDUP, self.kp, self.ki, self.sigma)

    @property
    def attitude(self) -> AuthorsAttitudeGains:
        return AuthorsAttitudeGains(AUTHORS_ATTITUDE, self.kp_rot, self.ki_rot, self.sigma_rot)

    @property
    def is_identity(self) -> bool:
        return False  # its attitude part never is (see authors_attitude)

    @property
    def label(self) -> str:
        p, a = self.position, self.attitude
        return f"authors' pose({p.kp:g},{p.ki:g},sigma={p.sigma:g}/{a.kp:g},{a.ki:g},sigma={a.sigma:g})"

    @property
    def pid(self) -> Gains:
        """The position part's PI."""
        return self.position.pid

    def with_gains(self, kp, ki, kd, T) -> "AuthorsPoseGains":
        return self._replace(kp=kp, ki=ki)


def _parse(rest: str) -> AuthorsPoseGains:
    if rest.count("/") != 1:
        raise BadInput(f"an authors_pose adviser is '{FORM}', got {AUTHORS_POSE + ':' + rest!r}")
    return AuthorsPoseGains.of((AUTHORS_POSE, *comma_parts(AUTHORS_POSE, FORM, rest.replace("/", ","))))


def _format(spec: AuthorsPoseGains) -> str:
    numbers = [f"{v:g}" for v in spec[1:]]
    return f"{AUTHORS_POSE}:{','.join(numbers[:3])}/{','.join(numbers[3:])}"


KIND = Kind(
    name=AUTHORS_POSE,
    spec=AuthorsPoseGains,
    form=FORM,
    parse=_parse,
    format=_format,
    build=lambda spec: PoseAdviser(
        AntiWindupAdviser(*f32(*spec.position[1:])), AuthorsAttitudeAdviser(*f32(*spec.attitude[1:]))
    ),
)
