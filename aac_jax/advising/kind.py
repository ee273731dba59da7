"""What one adviser kind is, for the registry (:mod:`aac_jax.advising.registry`).

A kind is one module (``pid``, ``adaptive``, ``antiwindup``, ``attitude``, ``pose``) holding its
spec (a NamedTuple: what configs, sweep specs, CLIs and tables carry), its adviser (a pytree the
env step runs) and a :class:`Kind` record of the four things the rest of the package asks of it:
parse its command-line text, format it back, label it (the spec's ``label``), and build its
adviser.  Every spec but the PID's serialises as ``(name, *numbers)``.  The helpers below parse
and format that form; :mod:`aac_jax.advising.banded` is the base of the kinds with a windup band.
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple, Protocol, runtime_checkable

import numpy as np

from aac_jax.errors import BadInput


@runtime_checkable
class Spec(Protocol):
    """What every kind's spec offers, whatever its kind (a NamedTuple, usually): the PID's
    :class:`~aac_jax.advising.pid.Gains` is one, a plug-in kind's spec another."""

    @classmethod
    def of(cls, value) -> "Spec":
        """The spec from its serialised form (BadInput if it is not one)."""
        ...

    @property
    def is_identity(self) -> bool:
        """True for the spec that leaves the error as it is ("no adviser")."""
        ...

    @property
    def label(self) -> str:
        """How tables and legends name it."""
        ...

    @property
    def pid(self) -> Any:
        """Its PID gains (``Gains``): what Routh-Hurwitz, ``tune`` and the gain columns read."""
        ...

    def with_gains(self, kp, ki, kd, T) -> "Spec":
        """The same kind with other PID gains."""
        ...


class Kind(NamedTuple):
    """One adviser kind, as the registry knows it."""

    name: str
    """Its tag: the first entry of its serialised tuple and the ``NAME:`` prefix of its text."""
    spec: type
    """Its spec class (with ``of``, ``is_identity``, ``label``, ``pid`` and ``with_gains``)."""
    form: str
    """How it is written on a command line."""
    parse: Callable[[str], Any]
    """The text after ``NAME:`` (the whole text for the PID) -> its spec; BadInput on bad text."""
    format: Callable[[Any], str]
    """Its spec -> the text :attr:`parse` reads back (with the ``NAME:`` prefix)."""
    build: Callable[[Any], Any]
    """Its spec -> its adviser."""
    check: Any = None
    """Its spec -> None, or BadInput when the spec cannot be built (pure Python: a config is checked
    without making JAX arrays); None: the spec's own ``of`` is its check."""


FLOAT32_MAX = float(np.finfo(np.float32).max)
"""The largest gain an adviser can hold: the program computes in float32 (1e308 became inf)."""


def representable(value: float) -> bool:
    """A gain float32 holds: finite, and within its range."""
    return math.isfinite(value) and abs(value) <= FLOAT32_MAX


def value_text(values) -> str:
    return repr(list(values))


def numbers_of(kind: str, values, count: int, form: str) -> tuple:
    """``count`` finite floats of a kind's serialised tuple ``(kind, *numbers)``, or BadInput naming ``form``."""
    values = tuple(values)
    if not values or values[0] != kind or len(values) != count + 1:
        raise BadInput(f"a {kind} adviser is {form}, got {value_text(values)}")
    try:
        numbers = tuple(float(v) for v in values[1:])
    except (TypeError, ValueError):
        raise BadInput(f"{kind} adviser gains must be numbers, got {value_text(values)}") from None
    if not all(representable(v) for v in numbers):
        raise BadInput(f"{kind} adviser gains must be finite in float32 (at most {FLOAT32_MAX:.3g}), got "
                       f"{value_text(values)}")  # fmt: skip
    return numbers


def comma_parts(name: str, form: str, rest: str) -> list[str]:
    """The comma-separated numbers of ``NAME:rest`` (BadInput on an empty one)."""
    parts = [p.strip() for p in rest.split(",")]
    if any(p == "" for p in parts):
        raise BadInput(f"adviser gains must be '{form}', got {name + ':' + rest!r}")
    return parts


def tagged(spec_class, name: str, form: str) -> Callable[[str], Any]:
    """The usual parse: ``NAME:n1,n2,...`` -> ``spec_class.of((name, n1, n2, ...))``."""
    return lambda rest: spec_class.of((name, *comma_parts(name, form, rest)))


def format_tagged(spec) -> str:
    """The usual format: ``NAME:n1,n2,...``."""
    return f"{spec[0]}:{','.join(f'{v:g}' for v in spec[1:])}"


def f32(*values):
    import jax.numpy as jnp

    return [jnp.asarray(v, jnp.float32) for v in values]
