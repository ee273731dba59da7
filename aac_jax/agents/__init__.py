"""The off-policy agents the trainer can run, by name (``TrainConfig.algo``, ``--algo``), in a
registry built like the env and adviser-kind registries.

* ``sac``: soft actor-critic, the paper's learner (:mod:`aac_jax.agents.sac`);
* ``td3``: TD3 (:mod:`aac_jax.agents.td3`);
* ``ddpg``: DDPG with target networks (:mod:`aac_jax.agents.ddpg`), added through
  :func:`register` alone, as an agent of one's own would be.

An agent module defines ``Settings`` (a frozen dataclass of its own static settings, each field
documented, with ``problems()``: given as ``TrainConfig.agent_settings`` / ``--agent-set
NAME=VALUE``) and an agent class with ``build(settings, network_spec, action_size)`` and the
protocol of :mod:`aac_jax.agents.base`.  It may define ``Hyper`` too: a ``flax.struct``
dataclass of its own traced hyperparameters (SAC's temperature learning rate and initial
temperature), documented and checked the same way, given as ``Hyperparameters.agent_hyper`` /
``--agent-hyper NAME=VALUE``; the trainer passes it as ``hp.agent``, float32 leaves that a
batch of runs of one program may differ in.  :func:`register` checks all of that when the
module is first loaded; modules load on first use, so importing this package loads no learner.  Every list
of agents (the CLI's help, sweep specs and their reports, the docs) reads :func:`names` and
:func:`label`.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import NamedTuple

from aac_jax.errors import BadInput

PROTOCOL = ("init", "act", "policy", "update", "temperature")
"""What an agent class must offer beside ``build`` (see :mod:`aac_jax.agents.base`)."""


class AgentEntry(NamedTuple):
    """One registered agent."""

    module: str
    """The module that defines it (imported on first use)."""
    cls: str
    """Its agent class in that module."""
    label: str
    """Its name in tables (SAC, TD3, ...; with HER: SAC+HER)."""


_AGENTS: dict[str, AgentEntry] = {}
_CHECKED: set = set()


def register(name: str, module: str, cls: str, label: str) -> None:
    """Add an agent by name; it is imported and checked (:func:`check`) when first used."""
    if not (isinstance(name, str) and name.isidentifier() and name.lower() == name):
        raise BadInput(f"an agent's name is a lower-case identifier, got {name!r}")
    if name in _AGENTS and _AGENTS[name] != AgentEntry(module, cls, label):
        raise BadInput(f"an agent {name!r} is registered already")
    _AGENTS[name] = AgentEntry(module, cls, label)


def names() -> tuple[str, ...]:
    return tuple(_AGENTS)


def label(name: str) -> str:
    """The agent's name in tables."""
    return _entry(name).label


def _entry(name: str) -> AgentEntry:
    if name not in _AGENTS:
        raise BadInput(f"unknown algo {name!r}; valid: {', '.join(_AGENTS)}")
    return _AGENTS[name]


def check(name: str):
    """The agent's module, its protocol checked: a ``Settings`` frozen dataclass whose fields all
    have defaults and that has ``problems()``, and an agent class with ``build`` and every method
    of :data:`PROTOCOL`.  BadInput names what is missing."""
    entry = _entry(name)
    try:
        module = importlib.import_module(entry.module)
    except ImportError as err:
        raise BadInput(f"agent {name!r}: cannot import {entry.module} ({err})") from None
    problems = _dataclass_problems(getattr(module, "Settings", None), "Settings")
    if hasattr(module, "Hyper"):  # optional: an agent may have no traced hyperparameters of its own
        problems += _dataclass_problems(module.Hyper, "Hyper")
    agent_cls = getattr(module, entry.cls, None)
    if agent_cls is None:
        problems.append(f"no agent class {entry.cls}")
    else:
        absent = [m for m in ("build", *PROTOCOL) if not callable(getattr(agent_cls, m, None))]
        if absent:
            problems.append(f"{entry.cls} has no {', '.join(absent)}")
    if problems:
        raise BadInput(f"agent {name!r} ({entry.module}) breaks the protocol: " + "; ".join(problems))
    _CHECKED.add(name)
    return module


def _dataclass_problems(cls, what: str) -> list[str]:
    """What keeps ``cls`` from being an agent's ``Settings`` or ``Hyper``."""
    if cls is None or not dataclasses.is_dataclass(cls):
        return [f"no {what} dataclass"]
    problems = []
    if not cls.__dataclass_params__.frozen:
        problems.append(f"its {what} is not frozen")
    if not callable(getattr(cls, "problems", None)):
        problems.append(f"its {what} has no problems()")
    missing = [f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING]
    if missing:
        problems.append(f"{what} fields without a default: {', '.join(missing)}")
    return problems


def _module(algo: str):
    return importlib.import_module(_entry(algo).module) if algo in _CHECKED else check(algo)


def settings(algo: str, overrides=()):
    """The agent's Settings with ``overrides`` ((field, value), ...) applied; BadInput on a bad one."""
    return _with_overrides(algo, _module(algo).Settings, overrides, "setting")


def hyper(algo: str, overrides=()):
    """The agent's Hyper with ``overrides`` ((field, value), ...) applied, or None for an agent
    without traced hyperparameters of its own (then any override is refused); BadInput on a bad one."""
    cls = getattr(_module(algo), "Hyper", None)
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
    cls = getattr(_module(algo), what, None)
    return tuple(f.name for f in dataclasses.fields(cls)) if cls is not None else ()


def _with_overrides(algo: str, cls, overrides, what: str):
    known = {f.name for f in dataclasses.fields(cls)}
    for name, _ in overrides:
        if name not in known:
            raise BadInput(f"{algo} has no {what} {name!r}; its {what}s: {', '.join(sorted(known))}")
    value = cls(**dict(overrides))
    problems = value.problems()
    if problems:
        raise BadInput(f"{algo}: " + "; ".join(problems))
    return value


def make(algo: str, overrides, spec, action_size: int):
    """Build the agent ``algo`` for a program (``spec``: :class:`aac_jax.agents.base.NetworkSpec`)."""
    module = _module(algo)
    return getattr(module, _entry(algo).cls).build(settings(algo, overrides), spec, action_size)


register("sac", "aac_jax.agents.sac", "SAC", "SAC")
register("td3", "aac_jax.agents.td3", "TD3", "TD3")
register("ddpg", "aac_jax.agents.ddpg", "DDPG", "DDPG")
