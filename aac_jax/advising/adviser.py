"""The advisers of Adviser-Actor-Critic, gathered: the protocols, the PID, an adaptive PID, an
anti-windup PI, and PIs on the rotation group (attitude) and on a pose.

Each kind is a module of its own (its spec, its adviser and its registry record:
:mod:`aac_jax.advising.registry`); this module re-exports them with the functions that build
advisers from specs.  :class:`AntiWindupAdviser`, :class:`AttitudeAdviser` and
:class:`PoseAdviser` are the advisers the authors' 2025 code puts in front of pretrained Fetch
and Shadow-Hand policies.  :func:`build` turns any adviser spec into its adviser.
"""

from __future__ import annotations

from aac_jax.advising.adaptive import AdaptivePIDAdviser, AdaptivePIDState
from aac_jax.advising.antiwindup import AntiWindupAdviser, AntiWindupState
from aac_jax.advising.attitude import AttitudeAdviser, quaternion_conjugate, quaternion_product
from aac_jax.advising.pid import PID, PIDAdviser, PIDState
from aac_jax.advising.pose import PoseAdviser, PoseState
from aac_jax.advising.protocol import Adviser, GoalAdviser, is_adviser, is_euclidean, show_goal
from aac_jax.advising.registry import build, build_all, common_kind, stack
from aac_jax.advising.specs import IDENTITY

__all__ = [
    "PID", "AdaptivePIDAdviser", "AdaptivePIDState", "Adviser", "AntiWindupAdviser", "AntiWindupState",
    "AttitudeAdviser", "GoalAdviser", "PIDAdviser", "PIDState", "PoseAdviser", "PoseState", "build",
    "build_all", "common_kind", "identity", "is_adviser", "is_euclidean", "quaternion_conjugate",
    "quaternion_product", "show_goal", "stack",
]  # fmt: skip


def identity() -> PIDAdviser:
    """The "no adviser" PID: it returns ``-e`` exactly."""
    return PID(*IDENTITY)
