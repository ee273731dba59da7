"""The off-policy agents the trainer can run, by name (``TrainConfig.algo``, ``--algo``), in a
registry of :mod:`aac_jax.plugins` (the mechanism the env and adviser-kind registries share).

* ``sac``: soft actor-critic, the paper's learner (:mod:`aac_jax.agents.sac`);
* ``td3``: TD3 (:mod:`aac_jax.agents.td3`);
* ``ddpg``: DDPG with target networks (:mod:`aac_jax.agents.ddpg`), added through
  :func:`register` alone, as an agent of one's own would be.

An agent is a class with ``build(settings, network_spec, action_size)`` and the protocol of
:mod:`aac_jax.agents.base`, and two class attributes: ``Settings`` (a frozen dataclass of its
own static settings, each field documented, with ``problems()``: given as
``TrainConfig.agent_settings`` / ``--agent-set NAME=VALUE``) and, optionally, ``Hyper`` (a
``flax.struct`` dataclass of its own traced hyperparameters, documented and checked the same
way, given as ``Hyperparameters.agent_hyper`` / ``--agent-hyper NAME=VALUE``; the trainer passes
it as ``hp.agent``, float32 leaves that a batch of runs of one program may differ in).  It may
name its table label as ``label`` (default: its name in capitals).

``register(name, agent)`` takes the class, or the text ``module:Class`` imported on first use;
installed plug-ins declare theirs as entry points of the group ``aac_jax.agents``.  The
protocol is checked once, when the class is first resolved, so importing this package loads no
learner.  Every list of agents (the CLI's help, sweep specs and their reports, the docs) reads
:func:`names` and :func:`label`.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Optional

from aac_jax import plugins
from aac_jax.errors import BadInput

PROTOCOL = ("init", "act", "policy", "update")
"""What an agent class must offer beside ``build`` (see :mod:`aac_jax.agents.base`); ``report``
(the metrics of a chunk's end) is optional."""


class AgentEntry(NamedTuple):
    """One registered agent, checked."""

    cls: type
    """Its agent class."""
    label: str
    """Its name in tables (SAC, TD3, ...; with HER: SAC+HER)."""
    settings: type
    """Its ``Settings`` dataclass."""
    hyper: Optional[type]
    """Its ``Hyper`` dataclass, or None for an agent without traced hyperparameters of its own."""


def _dataclass_problems(cls, what: str) -> list[str]:
    """What keeps ``cls`` from being an agent's ``Settings`` or ``Hyper``."""
    if cls is None or not dataclasses.is_dataclass(cls):
        return [f"no {what} dataclass (class attribute {what})"]
    problems = []
    if not cls.__dataclass_params__.frozen:
        problems.append(f"its {what} is not frozen")
    if not callable(getattr(cls, "problems", None)):
        problems.append(f"its {what} has no problems()")
    missing = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
    if missing:
        problems.append(f"{what} fields without a default: {', '.join(missing)}")
    return problems


def _checked(name: str, cls, options: dict) -> AgentEntry:
    """The registry's protocol check: a class with ``build`` and every method of :data:`PROTOCOL`,
    a ``Settings`` frozen dataclass whose fields all have defaults and that has ``problems()``, and
    likewise an optional ``Hyper``.  BadInput names what is missing."""
    problems = []
    if not isinstance(cls, type):
        problems.append(f"{cls!r} is not a class")
    else:
        absent = [m for m in ("build", *PROTOCOL) if not callable(getattr(cls, m, None))]
        if absent:
            problems.append(f"{cls.__name__} has no {', '.join(absent)}")
        problems += _dataclass_problems(getattr(cls, "Settings", None), "Settings")
        if getattr(cls, "Hyper", None) is not None:
            problems += _dataclass_problems(cls.Hyper, "Hyper")
    if problems:
        raise BadInput(f"agent {name!r} breaks the protocol: " + "; ".join(problems))
    label = options.get("label") or getattr(cls, "label", None) or name.upper()
    return AgentEntry(cls, str(label), cls.Settings, getattr(cls, "Hyper", None))


_AGENTS = plugins.Registry("agent", "aac_jax.agents", _checked)


def register(name: str, agent, label: Optional[str] = None, replace: bool = False) -> None:
    """Add an agent by name: its class, or ``module:Class`` imported and checked on first use."""
    if not (isinstance(name, str) and name.isidentifier() and name.lower() == name):
        raise BadInput(f"an agent's name is a lower-case identifier, got {name!r}")
    _AGENTS.register(name, agent, replace=replace, **({"label": label} if label else {}))


def unregister(name: str) -> None:
    """Remove an agent registered by :func:`register` (a test's own, say)."""
    _AGENTS.unregister(name)


def names() -> tuple[str, ...]:
    """Every registered agent, installed plug-ins included."""
    return _AGENTS.names()


def known(name: str) -> bool:
    """Whether ``name`` is a registered agent (nothing is imported)."""
    return name in _AGENTS


def check(name: str) -> AgentEntry:
    """The agent ``name``, imported and its protocol checked (BadInput names what is missing)."""
    try:
        return _AGENTS.get(name)
    except KeyError:
        raise BadInput(f"unknown algo {name!r}; valid: {', '.join(names())}") from None


def label(name: str) -> str:
    """The agent's name in tables."""
    return check(name).label


def run_label(algo: str, her: str) -> str:
    """The name of an agent with a HER setting in tables, headers and titles: SAC, SAC+HER, TD3,
    TD3+HER, ... (the agent's registered label; +HER for the future strategy, the paper's)."""
    return label(algo) + ("+HER" if her == "future" else "")


def settings(algo: str, overrides=()):
    """The agent's Settings with ``overrides`` ((field, value), ...) applied; BadInput on a bad one."""
    return _with_overrides(algo, check(algo).settings, overrides, "setting")


def hyper(algo: str, overrides=()):
    """The agent's Hyper with ``overrides`` ((field, value), ...) applied, or None for an agent
    without traced hyperparameters of its own (then any override is refused); BadInput on a bad one."""
    cls = check(algo).hyper
    if cls is None:
        if overrides:
            raise BadInput(f"{algo} has no traced hyperparameter {overrides[0][0]!r}: it has none of its own")
        return None
    return _with_overrides(algo, cls, overrides, "traced hyperparameter")


def traced_hyper(algo: str, overrides=()):
    """:func:`hyper` as the pytree the agent reads as ``hp.agent``: float32 leaves (``()`` if none)."""
    import jax
    import jax.numpy as jnp

    value = hyper(algo, overrides)
    return () if value is None else jax.tree.map(lambda v: jnp.asarray(v, jnp.float32), value)


def field_names(algo: str, what: str) -> tuple[str, ...]:
    """The names of the agent's ``Settings`` or ``Hyper`` fields (none for a missing Hyper)."""
    entry = check(algo)
    cls = entry.settings if what == "Settings" else entry.hyper
    return tuple(f.name for f in dataclasses.fields(cls)) if cls is not None else ()


def describe(algo: str, what: str) -> list[str]:
    """One help line per field of the agent's ``Settings`` or ``Hyper``: name, type, default, docstring."""
    from aac_jax import fields

    entry = check(algo)
    cls = entry.settings if what == "Settings" else entry.hyper
    return fields.describe(cls) if cls is not None else []


def _with_overrides(algo: str, cls, overrides, what: str):
    known_fields = {f.name for f in dataclasses.fields(cls)}
    for name, _ in overrides:
        if name not in known_fields:
            raise BadInput(f"{algo} has no {what} {name!r}; its {what}s: {', '.join(sorted(known_fields))}")
    value = cls(**dict(overrides))
    problems = value.problems()
    if problems:
        raise BadInput(f"{algo}: " + "; ".join(problems))
    return value


def make(algo: str, overrides, spec, action_size: int):
    """Build the agent ``algo`` for a program (``spec``: :class:`aac_jax.agents.base.NetworkSpec`)."""
    return check(algo).cls.build(settings(algo, overrides), spec, action_size)


def origin(name: str) -> Optional[str]:
    """Where the agent ``name`` came from (shipped, ``register()``, an installed entry point), or None."""
    entry = _AGENTS.entry(name)
    return entry.origin if entry else None


register("sac", "aac_jax.agents.sac:SAC", label="SAC")
register("td3", "aac_jax.agents.td3:TD3", label="TD3")
register("ddpg", "aac_jax.agents.ddpg:DDPG", label="DDPG")
