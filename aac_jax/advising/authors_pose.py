"""The authors' pose kind, as their 2025 code runs it on a 7-D goal: their position PI (the same
law as :mod:`~aac_jax.advising.antiwindup`) on the first three entries and their attitude PI
(:mod:`~aac_jax.advising.authors_attitude`, not the sound one) on the quaternion: spec
:class:`AuthorsPoseGains` (``authors_pose:kp,ki,sigma/kp,ki,sigma``), the pose kind's spec and
adviser with the authors' attitude part.  For reproducing their protocol only."""

from __future__ import annotations

from aac_jax.advising.authors_attitude import AuthorsAttitudeAdviser, AuthorsAttitudeGains
from aac_jax.advising.pose import PoseGains, pose_kind

AUTHORS_POSE = "authors_pose"
"""The kind tag of :class:`AuthorsPoseGains`."""


class AuthorsPoseGains(PoseGains):
    """Position and attitude gains of the authors' 7-D adviser; serialised as
    ``("authors_pose", kp, ki, sigma, kp_rot, ki_rot, sigma_rot)`` (their position sigma was 0 at
    ki = 0, where it acts on nothing; here it must be > 0)."""

    TAG = AUTHORS_POSE
    FORM = "('authors_pose', kp, ki, sigma, kp_rot, ki_rot, sigma_rot)"
    ATTITUDE = AuthorsAttitudeGains

    @property
    def label(self) -> str:
        p, a = self.position, self.attitude
        return f"authors' pose({p.kp:g},{p.ki:g},sigma={p.sigma:g}/{a.kp:g},{a.ki:g},sigma={a.sigma:g})"


KIND = pose_kind(AuthorsPoseGains, AuthorsAttitudeAdviser)
