"""AAC-JAX goal environments (importable as ``aac_jax.envs``).

``make(name, **overrides)`` builds an env from the registry; overrides are fields
of the env's frozen config dataclass.
"""
from __future__ import annotations

from .base import GoalEnv, GoalObs, State, config_with_overrides
from .mass_spring_damper import MassSpringDamper, MassSpringDamperConfig

_REGISTRY = {
    "mass_spring_damper": (MassSpringDamper, MassSpringDamperConfig),
}


def names() -> list[str]:
    """The registered env names."""
    return sorted(_REGISTRY)


def make(name: str, **overrides) -> GoalEnv:
    """Build the env ``name`` with its config fields overridden by ``overrides``."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    env_cls, config_cls = _REGISTRY[name]
    return env_cls(config_with_overrides(config_cls, name, overrides))


__all__ = ["GoalEnv", "GoalObs", "State", "make", "names", "MassSpringDamper", "MassSpringDamperConfig"]
