"""AAC-JAX goal environments (importable as ``aac_jax.envs``).

``make(name, **overrides)`` builds an env from the registry; overrides are fields of the
env's frozen config dataclass.  ``register(name, env_cls, config_cls, variants)`` adds an
env of your own (its class, or ``module:ClassName`` imported on first use), checked against
the GoalEnv protocol (:mod:`aac_jax.envs.registry`); installed plug-ins register theirs as
entry points of the group ``aac_jax.envs`` (:mod:`aac_jax.plugins`), and
``make("module:ClassName")`` or ``make("path/file.py:ClassName")`` imports and registers one.
"""

from __future__ import annotations

from .base import GoalEnv, GoalObs, Rules, State, config_with_overrides
from .fetch import FetchConfig, FetchPickAndPlace, FetchPush, FetchReach
from .mass_spring_damper import MassSpringDamper, MassSpringDamperConfig
from .quadcopter import Quadcopter, QuadcopterConfig
from .registry import check_built, make, names, protocol_problems, register, spec, unregister, variants
from .robot_arm import RobotArm, RobotArmConfig

for _name, _env, _config in (
    ("mass_spring_damper", MassSpringDamper, MassSpringDamperConfig),
    ("robot_arm", RobotArm, RobotArmConfig),
    ("quadcopter", Quadcopter, QuadcopterConfig),
    ("fetch_reach", FetchReach, FetchConfig),
    ("fetch_push", FetchPush, FetchConfig),
    ("fetch_pick_and_place", FetchPickAndPlace, FetchConfig),
):
    register(_name, _env, _config, tuple(getattr(_env, "variants", ("paper",))))

__all__ = [
    "GoalEnv",
    "GoalObs",
    "Rules",
    "State",
    "config_with_overrides",
    "check_built",
    "make",
    "names",
    "protocol_problems",
    "register",
    "spec",
    "unregister",
    "variants",
    "MassSpringDamper",
    "MassSpringDamperConfig",
    "RobotArm",
    "RobotArmConfig",
    "Quadcopter",
    "QuadcopterConfig",
    "FetchConfig",
    "FetchReach",
    "FetchPush",
    "FetchPickAndPlace",
]
