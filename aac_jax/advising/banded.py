"""The adviser kinds with a windup band (anti-windup, attitude, and the authors' attitude): their
shared spec fields and methods, :class:`BandedPI`, and :func:`banded_kind`, their registry record."""

from __future__ import annotations

from typing import NamedTuple

from aac_jax.advising.kind import Kind, f32, format_tagged, numbers_of, tagged, value_text
from aac_jax.advising.pid import Gains
from aac_jax.errors import BadInput


class BandedPI(NamedTuple):
    """The fields and shared methods of the PI kinds with a windup band (anti-windup, attitude):
    ``(kind, kp, ki, sigma)``. A kind subclasses it with its ``TAG``, ``FORM``, ``NAME`` (its
    label's word) and, where its band must be positive, nothing more: ``of`` checks it."""

    kind: str
    """The kind's tag."""
    kp: float
    """Proportional gain."""
    ki: float
    """Integral gain."""
    sigma: float
    """The windup band (> 0): what it bounds is the kind's (see its docstring)."""

    TAG = ""
    FORM = ""
    NAME = ""

    @classmethod
    def of(cls, value):
        kp, ki, sigma = numbers_of(cls.TAG, value, 3, cls.FORM)
        if sigma <= 0:
            raise BadInput(f"{cls.TAG} adviser needs sigma > 0, got {value_text(value)}")
        return cls(cls.TAG, kp, ki, sigma)

    @property
    def is_identity(self) -> bool:
        return (float(self.kp), float(self.ki)) == (1.0, 0.0)

    @property
    def label(self) -> str:
        if self.is_identity:
            return "none (1,0,0)"
        return f"{self.NAME}({self.kp:g},{self.ki:g},sigma={self.sigma:g})"

    @property
    def pid(self):
        """The PI inside the band (what Routh-Hurwitz judges)."""
        return Gains(self.kp, self.ki, 0.0)

    def with_gains(self, kp, ki, kd, T):
        return self._replace(kp=kp, ki=ki)


def banded_kind(spec_class, adviser_class) -> Kind:
    """The :class:`Kind` of a :class:`BandedPI` spec class, written ``TAG:kp,ki,sigma``, whose
    adviser is ``adviser_class(kp, ki, sigma)``."""
    form = f"{spec_class.TAG}:kp,ki,sigma"
    return Kind(
        name=spec_class.TAG,
        spec=spec_class,
        form=form,
        parse=tagged(spec_class, spec_class.TAG, form),
        format=format_tagged,
        build=lambda spec: adviser_class(*f32(*spec[1:])),
    )
