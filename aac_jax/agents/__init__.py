"""The off-policy agents the trainer can run, by name (``TrainConfig.algo``, ``--algo``).

* ``sac``: soft actor-critic, the paper's learner (:mod:`aac_jax.agents.sac`);
* ``td3``: TD3, and DDPG as its special case (:mod:`aac_jax.agents.td3`).

Each agent module defines ``Settings`` (a frozen dataclass of its own static settings,
given as ``TrainConfig.agent_settings`` / ``--agent-set NAME=VALUE``) and an agent class
with ``build(settings, network_spec, action_size)``.  Modules load on first use, so
importing this package loads no learner.  The protocol is in :mod:`aac_jax.agents.base`.
"""

from __future__ import annotations

import dataclasses
import importlib

from aac_jax.errors import BadInput

AGENTS = {"sac": ("aac_jax.agents.sac", "SAC"), "td3": ("aac_jax.agents.td3", "TD3")}
"""name: (module, agent class)."""


def names() -> tuple[str, ...]:
    return tuple(AGENTS)


def _module(algo: str):
    if algo not in AGENTS:
        raise BadInput(f"unknown algo {algo!r}; valid: {', '.join(AGENTS)}")
    return importlib.import_module(AGENTS[algo][0])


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
    return getattr(module, AGENTS[algo][1]).build(settings(algo, overrides), spec, action_size)
