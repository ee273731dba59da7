"""The off-policy agents the trainer can run, by name (``TrainConfig.algo``, ``--algo``), in a
registry built like the env and adviser-kind registries.

* ``sac``: soft actor-critic, the paper's learner (:mod:`aac_jax.agents.sac`);
* ``td3``: TD3 (:mod:`aac_jax.agents.td3`);
* ``ddpg``: DDPG with target networks (:mod:`aac_jax.agents.ddpg`), added through
  :func:`register` alone, as an agent of one's own would be.

An agent module defines ``Settings`` (a frozen dataclass of its own static settings, each field
documented, with ``problems()``: given as ``TrainConfig.agent_settings`` / ``--agent-set
NAME=VALUE``) and an agent class with ``build(settings, network_spec, action_size)`` and the
protocol of :mod:`aac_jax.agents.base`.  :func:`register` checks all of that when the module is
first loaded; modules load on first use, so importing this package loads no learner.  Every list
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
    problems = []
    settings_cls = getattr(module, "Settings", None)
    if settings_cls is None or not dataclasses.is_dataclass(settings_cls):
        problems.append("no Settings dataclass")
    else:
        if not settings_cls.__dataclass_params__.frozen:
            problems.append("its Settings is not frozen")
        if not callable(getattr(settings_cls, "problems", None)):
            problems.append("its Settings has no problems()")
        missing = [f.name for f in dataclasses.fields(settings_cls) if f.default is dataclasses.MISSING]
        if missing:
            problems.append(f"Settings fields without a default: {', '.join(missing)}")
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


def _module(algo: str):
    return importlib.import_module(_entry(algo).module) if algo in _CHECKED else check(algo)


def settings(algo: str, overrides=()):
    """The agent's Settings with ``overrides`` ((field, value), ...) applied; BadInput on a bad one."""
    cls = _module(algo).Settings
    known = {f.name for f in dataclasses.fields(cls)}
    for name, _ in overrides:
        if name not in known:
            raise BadInput(f"{algo} has no setting {name!r}; its settings: {', '.join(sorted(known))}")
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
