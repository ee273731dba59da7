"""The registry of adviser kinds, built like the env registry: what the CLI, configs, sweep specs
and tables read.

Each kind is one module (:mod:`~aac_jax.advising.pid`, :mod:`~aac_jax.advising.adaptive`,
:mod:`~aac_jax.advising.antiwindup`, :mod:`~aac_jax.advising.attitude`,
:mod:`~aac_jax.advising.pose`, and the authors' own attitude and pose advisers,
:mod:`~aac_jax.advising.authors_attitude` and :mod:`~aac_jax.advising.authors_pose`, kept to
reproduce their protocol) with a :class:`~aac_jax.advising.kind.Kind` record: its spec,
how it is parsed from and formatted to text, its label (the spec's) and its adviser.
:func:`register` adds a kind of one's own (its record, or ``name, "module:KIND"`` imported on
first use; installed plug-ins declare theirs as entry points of the group
``aac_jax.adviser_kinds``: :mod:`aac_jax.plugins`); nothing else changes for it.  The shipped
kinds are registered by reference too, so a kind's module loads when it is first asked for.

* :func:`spec_of`: the spec of a value (a spec, PID numbers, or ``[kind, *numbers]`` as JSON saves it);
* :func:`parse_spec` / :func:`format_spec`: ``kp,ki,kd[,T]`` or ``KIND:numbers``, both ways;
* :func:`build`, :func:`common_kind`, :func:`build_all`, :func:`stack`: advisers from specs,
  all of one program's as one kind so that they batch.
"""

from __future__ import annotations

import math
from typing import Optional

import jax
import jax.numpy as jnp

from aac_jax import plugins
from aac_jax.advising import pid
from aac_jax.advising.kind import Kind
from aac_jax.errors import BadInput

DEFAULT_KIND = "pid"
"""The kind of an adviser written without a ``KIND:`` prefix (bare numbers, ``kp,ki,kd[,T]``): the
paper's. Only its text form is special: it is registered, looked up, built and stacked as any kind."""
SPEC_METHODS = ("of", "is_identity", "label", "pid", "with_gains")
"""What every kind's spec class offers (see :class:`~aac_jax.advising.kind.Kind`)."""
PROBE_GAINS = (pid.Gains(1.3, 0.1, 0.1), pid.Gains(0.7, 0.25, 0.0, 0.2), pid.Gains(1.0, 0.0, 0.0))
"""The PIDs a kind's ``from_gains`` is tried on at registration."""


def _same_pid(got, given: pid.Gains) -> bool:
    """Whether a converted spec's PID gains are the ones it was made from (T counts only with a Kd)."""
    try:
        got = pid.Gains.of(got)
    except (BadInput, TypeError):
        return False
    if not all(math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=1e-12) for a, b in zip(got[:3], given[:3])):
        return False
    return given.kd == 0 or math.isclose(float(got.T), float(given.T), rel_tol=1e-9)


def _checked(name: str, kind, options: dict) -> Kind:
    """The registry's protocol check: a :class:`Kind` of this name whose spec has every method of
    :data:`SPEC_METHODS`, and whose ``from_gains`` (if it has one: PIDs then join its programs)
    either refuses a PID it cannot express (BadInput) or keeps its gains: a kind that dropped a
    Kd would be labelled, and tuned, as the PID it is not."""
    if not isinstance(kind, Kind):
        raise BadInput(f"adviser kind {name!r}: expected an aac_jax.advising.kind.Kind record, got {kind!r}")
    if kind.name != name:
        raise BadInput(f"adviser kind {name!r}: its Kind record is named {kind.name!r}")
    for method in SPEC_METHODS:
        if not hasattr(kind.spec, method):
            raise BadInput(f"adviser kind {name!r}: its spec {kind.spec.__name__} has no {method!r}")
    from_gains = getattr(kind.spec, "from_gains", None)
    for gains in PROBE_GAINS if from_gains is not None else ():
        try:
            converted = from_gains(gains)
        except BadInput:
            continue  # it cannot express these gains, and says so
        if not _same_pid(converted.pid, gains):
            raise BadInput(
                f"adviser kind {name!r}: from_gains({gains.label}) gives {converted.label}, whose PID gains "
                f"{tuple(converted.pid)} are not the ones given; refuse (BadInput) a PID the kind cannot express"
            )
    return kind


_KINDS = plugins.Registry("adviser kind", "aac_jax.adviser_kinds", _checked)


def register(kind, reference: Optional[str] = None, replace: bool = False) -> None:
    """Add an adviser kind: its :class:`Kind` record (checked now), or its name and the text
    ``module:NAME`` of its record (imported and checked on first use)."""
    if isinstance(kind, Kind):
        if reference is not None:
            raise BadInput("register a Kind record alone, or a name and a module:NAME reference")
        _KINDS.register(kind.name, kind, replace=replace)
        return
    if not (isinstance(kind, str) and kind.isidentifier() and plugins.is_reference(reference)):
        raise BadInput(f"register(KIND) or register(name, 'module:NAME'), got {kind!r}, {reference!r}")
    _KINDS.register(kind, reference, replace=replace)


def origin(name: str) -> Optional[str]:
    """Where adviser kind ``name`` came from (shipped, ``register()``, an installed entry point), or None."""
    entry = _KINDS.entry(name)
    return entry.origin if entry else None


def unregister(name: str) -> None:
    """Remove an adviser kind (a test's own, say)."""
    _KINDS.unregister(name)


for _name in ("pid", "adaptive", "antiwindup", "attitude", "pose", "authors_attitude", "authors_pose"):
    register(_name, f"aac_jax.advising.{_name}:KIND")


def names() -> tuple[str, ...]:
    """Every registered kind, installed plug-ins included."""
    return _KINDS.names()


def _unknown(name: str, where: str = "") -> BadInput:
    known = ", ".join(f"{k} (no prefix, or {k}:)" if k == DEFAULT_KIND else k for k in names())
    return BadInput(f"unknown adviser kind {name!r}{where}; known: {known}")


def get(name: str) -> Kind:
    """The kind registered as ``name`` (BadInput naming every kind if none is)."""
    if name not in _KINDS:
        raise _unknown(name)
    return _KINDS.get(name)


def _all() -> dict:
    return _KINDS.resolved()


def spec_types() -> tuple[type, ...]:
    """Every registered spec class."""
    return tuple(k.spec for k in _all().values())


def of_spec(spec) -> Kind:
    """The kind of a spec."""
    default = get(DEFAULT_KIND)
    if type(spec) is default.spec:  # looked up first: a PID never loads the other kinds' modules
        return default
    tag = spec[0] if isinstance(spec, tuple) and spec and isinstance(spec[0], str) else None
    candidates = [_KINDS.get(tag)] if tag in _KINDS else list(_all().values())
    for kind in candidates:
        if type(spec) is kind.spec:
            return kind
    raise BadInput(f"{spec!r} is not an adviser spec of a registered kind")


def spec_of(value):
    """The adviser spec of a value: a spec, its command-line text (``"1.3,0.1,0.1"``,
    ``"antiwindup:1,0.3,0.1"``: :func:`parse_spec`), a 3- or 4-sequence of numbers (PID gains), or
    a sequence that starts with its kind (``["adaptive", kp, ki, kd, ...]``, as JSON saves it)."""
    if type(value) is get(DEFAULT_KIND).spec:  # before spec_types(), which loads every kind's module
        return value
    if isinstance(value, str):
        return parse_spec(value)
    if isinstance(value, tuple) and type(value) is not tuple and isinstance(value, spec_types()):
        return value  # a spec (a NamedTuple) of a registered kind
    values = tuple(value)
    if values and isinstance(values[0], str):
        if values[0] == DEFAULT_KIND:  # its tagged form; it serialises as bare numbers
            return get(DEFAULT_KIND).spec.of(values[1:])
        return get(values[0]).spec.of(values)
    return get(DEFAULT_KIND).spec.of(values)


def parse_spec(text: str):
    """Parse ``"kp,ki,kd[,T]"`` (a PID) or ``"KIND:numbers"`` (every kind's form: :func:`forms`)."""
    text = str(text).strip()
    name, sep, rest = text.partition(":")
    if not sep:
        return get(DEFAULT_KIND).parse(text)
    name = name.strip()
    if name not in _KINDS:
        raise _unknown(name, f" in {text!r}")
    return _KINDS.get(name).parse(rest)


def format_spec(spec) -> str:
    """The text :func:`parse_spec` reads back."""
    spec = spec_of(spec)
    return of_spec(spec).format(spec)


def forms() -> dict[str, str]:
    """How each kind is written on a command line."""
    return {k.name: k.form for k in _all().values()}


def convert(spec, kind: Optional[type] = None):
    """The spec of ``spec`` (any form :func:`spec_of` reads) as kind ``kind`` (a spec class): a PID
    joins another kind through its ``from_gains``, so that advisers of mixed specs share one
    pytree and stack.  Pure Python."""
    spec = spec_of(spec)
    if kind is not None and kind is not type(spec) and isinstance(spec, pid.Gains):
        if not hasattr(kind, "from_gains"):
            raise BadInput(f"a PID cannot join {kind.__name__} advisers in one program")
        spec = kind.from_gains(spec)
    return spec


def check(spec, kind: Optional[type] = None):
    """:func:`convert`, then the kind's own check that its adviser can be built (BadInput if not),
    without building it: checking a config makes no JAX array.  Returns the converted spec."""
    spec = convert(spec, kind)
    record = of_spec(spec)
    (record.check or record.spec.of)(spec)
    return spec


def build(spec, kind: Optional[type] = None):
    """The adviser (a pytree) of an adviser spec (any registered kind's, or its JSON list).
    ``kind`` (a spec class with ``from_gains``) converts a PID spec to that kind's equivalent, so
    that advisers of mixed specs share one pytree and stack."""
    spec = convert(spec, kind)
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
