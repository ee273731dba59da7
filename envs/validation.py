"""Checks of an env config's fields at ``envs.make`` time, each error naming the valid range.

Every field is checked against the type of its default (a float must be a finite number,
an int a whole number, a tuple of numbers one of the same length with finite entries, a
str one of the listed choices where there are choices); the env module adds the ranges.
"""

from __future__ import annotations

import dataclasses
import math
from numbers import Integral, Real
from typing import NamedTuple

from aac_jax.errors import BadInput


class Range(NamedTuple):
    """A closed or open interval; ``text`` is how the error message states it."""

    low: float
    high: float
    low_open: bool
    text: str

    def holds(self, value) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high


POSITIVE = Range(0.0, math.inf, True, "> 0")
NONNEGATIVE = Range(0.0, math.inf, False, ">= 0")
COUNT = Range(1, math.inf, False, ">= 1")


def _numbers(value):
    if isinstance(value, (list, tuple)):
        for v in value:
            yield from _numbers(v)
    else:
        yield value


def _shape(value):
    if isinstance(value, (list, tuple)):
        return (len(value),) + (_shape(value[0]) if value and isinstance(value[0], (list, tuple)) else ())
    return ()


def validate(env: str, config, ranges: dict, choices: dict = {}, only=None) -> None:
    """Raise BadInput naming the first field of ``config`` that is out of its type or range
    (``only``: check just these fields)."""
    for field in dataclasses.fields(config):
        if only is not None and field.name not in only:
            continue
        name, value, default = field.name, getattr(config, field.name), field.default
        where = f"{env}: {name}"
        if name in choices:
            if value not in choices[name]:
                raise BadInput(f"{where} must be one of {', '.join(map(str, choices[name]))}, got {value!r}")
            continue
        if value is None and default is None:
            continue
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise BadInput(f"{where} must be true or false, got {value!r}")
            continue
        if isinstance(default, str):
            if not isinstance(value, str):
                raise BadInput(f"{where} must be a string, got {value!r}")
            continue
        if isinstance(default, Integral):
            if isinstance(value, bool) or not isinstance(value, Integral):
                raise BadInput(f"{where} must be a whole number, got {value!r}")
        elif isinstance(default, (tuple, list)) or isinstance(value, (tuple, list)):
            if not isinstance(value, (tuple, list)) or not value:
                raise BadInput(f"{where} must be a non-empty list of numbers, got {value!r}")
            if isinstance(default, (tuple, list)):
                want, got = _shape(default), _shape(value)
                if got[1:] != want[1:] or (len(want) == 1 and got != want):
                    shape = "x".join(str(n) for n in want) if len(want) == 1 else "N x " + "x".join(map(str, want[1:]))
                    raise BadInput(f"{where} must have shape {shape}, got {value!r}")
        for number in _numbers(value):
            if isinstance(number, bool) or not isinstance(number, Real) or not math.isfinite(number):
                kind = "hold finite numbers" if isinstance(value, (tuple, list)) else "be a finite number"
                raise BadInput(f"{where} must {kind}, got {value!r}")
            if name in ranges and not ranges[name].holds(number):
                raise BadInput(f"{where} must be {ranges[name].text}, got {value!r}")
