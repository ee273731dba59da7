"""AAC-JAX goal environments (importable as ``aac_jax.envs``).

``make(name, **overrides)`` builds an env from the registry; overrides are fields
of the env's frozen config dataclass.
"""

from __future__ import annotations

import dataclasses

from .base import GoalEnv, GoalObs, State, config_with_overrides
from .mass_spring_damper import MassSpringDamper, MassSpringDamperConfig
from .quadcopter import Quadcopter, QuadcopterConfig
from .robot_arm import RobotArm, RobotArmConfig

_REGISTRY = {
    "mass_spring_damper": (MassSpringDamper, MassSpringDamperConfig),
    "robot_arm": (RobotArm, RobotArmConfig),
    "quadcopter": (Quadcopter, QuadcopterConfig),
}


def names() -> list[str]:
    """The registered env names."""
    return sorted(_REGISTRY)


def variants(name: str) -> tuple:
    """The variants of env ``name``; the first, "paper", is the default."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    return tuple(getattr(_REGISTRY[name][0], "variants", ("paper",)))


def make(name: str, variant: str = "paper", **overrides) -> GoalEnv:
    """Build the env ``name`` (``variant``: "paper" = the authors' constants) with config overrides."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown env {name!r}; valid envs: {', '.join(names())}")
    env_cls, config_cls = _REGISTRY[name]
    valid = variants(name)
    if variant not in valid:
        raise ValueError(f"unknown variant {variant!r} for env {name!r}; valid variants: {', '.join(valid)}")
    if "variant" in {f.name for f in dataclasses.fields(config_cls)}:
        overrides = dict(overrides, variant=variant)
    return env_cls(config_with_overrides(config_cls, name, overrides))


__all__ = [
    "GoalEnv",
    "GoalObs",
    "State",
    "make",
    "names",
    "variants",
    "MassSpringDamper",
    "MassSpringDamperConfig",
    "RobotArm",
    "RobotArmConfig",
    "Quadcopter",
    "QuadcopterConfig",
]
