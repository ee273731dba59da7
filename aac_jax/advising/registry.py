"""The registry of adviser kinds, built like the env registry: what the CLI, configs, sweep specs
and tables read.

Each kind is one module (:mod:`~aac_jax.advising.pid`, :mod:`~aac_jax.advising.adaptive`,
:mod:`~aac_jax.advising.antiwindup`, :mod:`~aac_jax.advising.attitude`,
:mod:`~aac_jax.advising.pose`, and the authors' own attitude and pose advisers,
:mod:`~aac_jax.advising.authors_attitude` and :mod:`~aac_jax.advising.authors_pose`, kept to
reproduce their protocol) with a :class:`~aac_jax.advising.kind.Kind` record: its spec,
how it is parsed from and formatted to text, its label (the spec's) and its adviser.
:func:`register` adds a kind of one's own; nothing else changes for it.

* :func:`spec_of`: the spec of a value (a spec, PID numbers, or ``[kind, *numbers]`` as JSON saves it);
* :func:`parse_spec` / :func:`format_spec`: ``kp,ki,kd[,T]`` or ``KIND:numbers``, both ways;
* :func:`build`, :func:`common_kind`, :func:`build_all`, :func:`stack`: advisers from specs,
  all of one program's as one kind so that they batch.
"""

from __future__ import annotations

from typing import Optional

import jax
import jax.numpy as jnp

from aac_jax.advising import adaptive, antiwindup, attitude, authors_attitude, authors_pose, pid, pose
from aac_jax.advising.kind import Kind
from aac_jax.errors import BadInput

_KINDS: dict[str, Kind] = {}


def register(kind: Kind) -> Kind:
    """Add an adviser kind (its name unused so far, its spec a NamedTuple class whose tuple starts
    with the name)."""
    if kind.name in _KINDS:
        raise BadInput(f"an adviser kind {kind.name!r} is registered already")
    for method in ("of", "is_identity", "label", "pid", "with_gains"):
        if not hasattr(kind.spec, method):
            raise BadInput(f"adviser kind {kind.name!r}: its spec {kind.spec.__name__} has no {method!r}")
    _KINDS[kind.name] = kind
    return kind


for _module in (pid, adaptive, antiwindup, attitude, pose, authors_attitude, authors_pose):
    register(_module.KIND)


def get(name: str) -> Kind:
    if name not in _KINDS or name == "pid":
        known = ", ".join(k for k in _KINDS if k != "pid")
        raise BadInput(f"unknown adviser kind {name!r}; known: pid (no prefix, or pid:), {known}")
    return _KINDS[name]


def spec_types() -> tuple[type, ...]:
    """Every registered spec class."""
    return tuple(k.spec for k in _KINDS.values())


def of_spec(spec) -> Kind:
    """The kind of a spec."""
    for kind in _KINDS.values():
        if type(spec) is kind.spec:
            return kind
    raise BadInput(f"{spec!r} is not an adviser spec of a registered kind")


def spec_of(value):
    """The adviser spec of a value: a spec, its command-line text (``"1.3,0.1,0.1"``,
    ``"antiwindup:1,0.3,0.1"``: :func:`parse_spec`), a 3- or 4-sequence of numbers (PID gains), or
    a sequence that starts with its kind (``["adaptive", kp, ki, kd, ...]``, as JSON saves it)."""
    if isinstance(value, spec_types()):
        return value
    if isinstance(value, str):
        return parse_spec(value)
    values = tuple(value)
    if values and isinstance(values[0], str):
        if values[0] not in _KINDS or values[0] == "pid":
            raise BadInput(f"unknown adviser kind {values[0]!r}; known: {', '.join(_KINDS)}")
        return _KINDS[values[0]].spec.of(values)
    return pid.Gains.of(values)


def parse_spec(text: str):
    """Parse ``"kp,ki,kd[,T]"`` (a PID) or ``"KIND:numbers"`` (every kind's form: :func:`forms`)."""
    text = str(text).strip()
    name, sep, rest = text.partition(":")
    if not sep:
        return pid.KIND.parse(text)
    name = name.strip()
    if name == "pid":  # the explicit form of the default kind
        return pid.KIND.parse(rest)
    if name not in _KINDS:
        known = ", ".join(k for k in _KINDS if k != "pid")
        raise BadInput(f"unknown adviser kind {name!r} in {text!r}; known: pid (no prefix, or pid:), {known}")
    return _KINDS[name].parse(rest)


def format_spec(spec) -> str:
    """The text :func:`parse_spec` reads back."""
    spec = spec_of(spec)
    return of_spec(spec).format(spec)


def forms() -> dict[str, str]:
    """How each kind is written on a command line."""
    return {k.name: k.form for k in _KINDS.values()}


def build(spec, kind: Optional[type] = None):
    """The adviser (a pytree) of an adviser spec (any registered kind's, or its JSON list).
    ``kind`` (a spec class with ``from_gains``) converts a PID spec to that kind's equivalent, so
    that advisers of mixed specs share one pytree and stack."""
    spec = spec_of(spec)
    if kind is not None and kind is not type(spec) and isinstance(spec, pid.Gains):
        if not hasattr(kind, "from_gains"):
            raise BadInput(f"a PID cannot join {kind.__name__} advisers in one program")
        spec = kind.from_gains(spec)
    return of_spec(spec).build(spec)


def common_kind(specs) -> type:
    """The one spec class that every adviser of ``specs`` can be built as (PIDs join any kind
    that can express them)."""
    classes = {type(spec_of(s)) for s in specs} - {pid.Gains}
    if len(classes) > 1:
        names_ = ", ".join(sorted(k.__name__ for k in classes))
        raise BadInput(f"one program takes PIDs and at most one other adviser kind, got {names_}")
    return classes.pop() if classes else pid.Gains


def build_all(specs) -> list:
    """Every spec built as their :func:`common_kind`, ready to :func:`stack`."""
    specs = list(specs)
    kind = common_kind(specs)
    return [build(s, kind) for s in specs]


def stack(advisers: list):
    """Stack advisers of one kind (see :func:`build_all`) along a new leading axis, for vmap."""
    if not advisers:
        raise BadInput("stack needs at least one adviser")
    if len({type(a) for a in advisers}) != 1:
        raise BadInput("stacked advisers must be of one kind (build them with build_all)")
    if (
        isinstance(advisers[0], pid.PIDAdviser)
        and len({(p.integral_limit, p.output_limit, p.bumpless) for p in advisers}) != 1
    ):
        raise BadInput("stacked PIDs must share integral_limit, output_limit and bumpless")
    return jax.tree.map(lambda *xs: jnp.stack([jnp.asarray(x, jnp.float32) for x in xs]), *advisers)
