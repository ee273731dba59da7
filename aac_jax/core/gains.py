"""PID adviser gains as one type: ``Gains(kp, ki, kd, T=0.1)``.

Gains travel through configs, sweep specs, CLIs, result tables and figures.  This is where
they are parsed, completed to four values, labelled, and recognised as the identity adviser
(``Kp=1, Ki=Kd=0``: the synthetic error is ``-e``, i.e. no adviser).  A ``Gains`` is a
NamedTuple, so it hashes, compares and serialises to JSON as the plain 4-tuple it stands for.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Union

DEFAULT_T = 0.1
"""Filter constant of the derivative term when none is given (REFERENCE.md, the adviser)."""


class Gains(NamedTuple):
    """``(Kp, Ki, Kd, T)`` of one PID adviser."""

    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain."""
    kd: float
    """Derivative gain."""
    T: float = DEFAULT_T
    """Filter time constant of the derivative term (s), > 0."""

    @classmethod
    def of(cls, value: Union["Gains", Sequence[float]]) -> "Gains":
        """Gains from a 3- or 4-sequence of numbers (a tuple, a JSON list, a Gains)."""
        values = tuple(value)
        if len(values) not in (3, 4):
            raise ValueError(f"adviser gains are (kp, ki, kd) or (kp, ki, kd, T), got {value!r}")
        try:
            return cls(*(float(v) for v in values))
        except (TypeError, ValueError):
            raise ValueError(f"adviser gains must be numbers, got {value!r}") from None

    @classmethod
    def parse(cls, text: str) -> "Gains":
        """Parse ``"kp,ki,kd"`` or ``"kp,ki,kd,T"``, with a one-line error on bad input."""
        parts = [p.strip() for p in str(text).split(",")]
        if len(parts) not in (3, 4) or any(p == "" for p in parts):
            raise ValueError(f"adviser gains must be 'kp,ki,kd' or 'kp,ki,kd,T', got {text!r}")
        try:
            gains = cls(*(float(p) for p in parts))
        except ValueError:
            raise ValueError(f"adviser gains must be numbers, got {text!r}") from None
        if not all(math.isfinite(v) for v in gains):
            raise ValueError(f"adviser gains must be finite, got {text!r}")
        if gains.T <= 0:
            raise ValueError(f"adviser filter constant T must be > 0, got {text!r}")
        return gains

    @property
    def is_identity(self) -> bool:
        """True for the "no adviser" gains (Kp=1, Ki=Kd=0, any T)."""
        return (float(self.kp), float(self.ki), float(self.kd)) == (1.0, 0.0, 0.0)

    @property
    def label(self) -> str:
        """How tables and legends name this adviser."""
        if self.is_identity:
            return "none (1,0,0)"
        return f"PID({self.kp:g},{self.ki:g},{self.kd:g},T={self.T:g})"


IDENTITY = Gains(1.0, 0.0, 0.0)
"""The "no adviser" gains: the synthetic error is ``-e`` exactly."""

PAPER_EVAL = Gains(1.3, 0.1, 0.1)
"""The paper's evaluation adviser (Section 5)."""
