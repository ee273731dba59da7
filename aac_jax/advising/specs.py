"""Adviser specs: what configs, sweep specs, CLIs, result tables and figures carry for one adviser.

PID gains are one type, ``Gains(kp, ki, kd, T=0.1)``; every other kind's spec serialises as
``(kind, *numbers)``.  Each kind lives in its own module with its adviser
(:mod:`aac_jax.advising.registry` is their registry); this module gathers the specs and the
functions that read any of them: :func:`spec_of`, :func:`parse_spec`, :func:`format_spec`,
:func:`label_of`, and the identity (``Kp=1, Ki=Kd=0``: no adviser).
"""

from __future__ import annotations

from aac_jax.advising.adaptive import ADAPTIVE, AdaptiveGains
from aac_jax.advising.antiwindup import ANTIWINDUP, AntiWindupGains
from aac_jax.advising.attitude import ATTITUDE, AttitudeGains
from aac_jax.advising.kind import Spec
from aac_jax.advising.pid import DEFAULT_T, Gains
from aac_jax.advising.pose import POSE, PoseGains
from aac_jax.advising.registry import format_spec, parse_spec, spec_of, spec_types

__all__ = [
    "ADAPTIVE", "ANTIWINDUP", "ATTITUDE", "POSE", "DEFAULT_T", "IDENTITY", "PAPER_EVAL",
    "AdaptiveGains", "AdviserSpec", "AntiWindupGains", "AttitudeGains", "Gains", "PoseGains",
    "Spec", "format_spec", "label_of", "parse_spec", "spec_of", "spec_types",
]  # fmt: skip

AdviserSpec = Spec
"""What configs, sweep specs, CLIs and tables carry for one adviser: the spec of any registered kind,
the shipped ones and plug-ins' alike (:class:`~aac_jax.advising.kind.Spec`)."""


def label_of(text: str) -> str:
    """The label of an adviser given as the text :func:`format_spec` writes."""
    return spec_of(parse_spec(text)).label


IDENTITY = Gains(1.0, 0.0, 0.0)
"""The "no adviser" gains: the synthetic error is ``-e`` exactly."""

PAPER_EVAL = Gains(1.3, 0.1, 0.1)
"""The paper's evaluation adviser (Section 5)."""
