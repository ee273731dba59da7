"""The public env registry: the shipped envs and any a researcher adds.

``register(name, env_cls, config_cls=None, variants=None)`` adds an env: its class, checked
against the :class:`~aac_jax.envs.base.GoalEnv` protocol now, or the text ``module:ClassName``,
imported and checked on first use (:mod:`aac_jax.plugins`, the mechanism of every registry;
installed plug-ins declare theirs as entry points of the group ``aac_jax.envs``).
``make(name)`` builds one.  A name of the form ``module:ClassName`` or
``path/to/file.py:ClassName`` that nobody registered is imported and registered under itself,
so an env defined outside the package runs from the CLI (``aac-jax train --env
examples/tilted_puck.py:TiltedPuck``) and from sweep specs.  An env class names its config
dataclass as ``config_class`` (and may list ``variants``) where ``register`` is not given them.

The protocol, checked at registration:

* the env class subclasses ``GoalEnv`` and implements its four physics hooks,
  ``_sample_initial(key)``, ``_eval_initial(index)``, ``_physics_step(data, action)`` and
  ``_observe(data)``; ``GoalEnv`` builds the pure ``reset``/``step``/``eval_reset``/
  ``auto_reset`` from them, with the adviser's memory in ``State.adviser``;
* it has a ``name`` and ``rules = Rules(compute_reward, is_success, is_failure)``: plain
  functions of arrays (any leading batch shape) with the env config as their last argument.
  HER relabels with them, so ``compute_reward(achieved_goal, desired_goal, action,
  observation)`` and ``is_success(achieved_goal, desired_goal)`` may depend on nothing but
  their arguments, and ``is_failure(observation)`` not on the goal;
* its config is a frozen dataclass whose every field has a default (the default env).

And when it is built (``make``): ``observation_size``, ``goal_size``, ``action_size``,
``max_steps`` and ``num_eval_episodes`` are positive integers and ``dt`` a positive number;
for an env from outside the package, the hooks are traced abstractly (``jax.eval_shape``) and
their outputs checked against those sizes, so a goal of the wrong size is one line naming the
hook rather than a traceback from deep inside training.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import math
import os
import warnings
from numbers import Integral, Real
from typing import NamedTuple

from aac_jax import plugins
from aac_jax.errors import BadInput

from . import validation
from .base import GoalEnv, Rules, config_with_overrides

HOOKS = ("_sample_initial", "_eval_initial", "_physics_step", "_observe")
SIZES = ("observation_size", "goal_size", "action_size", "max_steps", "num_eval_episodes")


class EnvSpec(NamedTuple):
    """One registered env."""

    env_cls: type
    config_cls: type
    variants: tuple


def protocol_problems(env_cls, config_cls) -> list[str]:
    """What ``env_cls``/``config_cls`` lack of the GoalEnv protocol (empty when nothing)."""
    if not (inspect.isclass(env_cls) and issubclass(env_cls, GoalEnv)):
        return [f"{env_cls!r} is not a subclass of aac_jax.envs.GoalEnv"]
    problems = [
        f"physics hook {hook}() is not implemented"
        for hook in HOOKS
        if getattr(env_cls, hook, None) is getattr(GoalEnv, hook)
    ]
    if not isinstance(getattr(env_cls, "name", None), str) or env_cls.name == GoalEnv.name:
        problems.append("class attribute name (a str naming the env) is missing")
    rules = getattr(env_cls, "rules", None)
    if not isinstance(rules, Rules):
        problems.append("class attribute rules = Rules(compute_reward, is_success, is_failure) is missing")
    else:
        problems += [f"rules.{field} is not callable" for field in Rules._fields if not callable(getattr(rules, field))]
    if not (dataclasses.is_dataclass(config_cls) and inspect.isclass(config_cls)):
        problems.append(f"config {config_cls!r} is not a dataclass")
    else:
        if not config_cls.__dataclass_params__.frozen:
            problems.append(f"config {config_cls.__name__} is not frozen (@dataclasses.dataclass(frozen=True))")
        missing = [
            f.name
            for f in dataclasses.fields(config_cls)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        ]
        if missing:
            problems.append(f"config fields without a default: {', '.join(missing)}")
    return problems


def _checked(name: str, env_cls, options: dict) -> EnvSpec:
    """The registry's protocol check: the env class (its config class and variants given at
    registration, else its ``config_class`` and ``variants``) -> its EnvSpec, or BadInput."""
    config_cls = options.get("config_cls") or getattr(env_cls, "config_class", None)
    if config_cls is None:
        raise BadInput(f"env {name!r}: the class names no config dataclass (class attribute config_class)")
    variants = options.get("variants") or tuple(getattr(env_cls, "variants", ("paper",)))
    problems = protocol_problems(env_cls, config_cls)
    if not variants or not all(isinstance(v, str) for v in variants):
        problems.append(f"variants must be a non-empty tuple of names, got {variants!r}")
    if problems:
        raise BadInput(f"cannot register env {name!r}: " + "; ".join(problems))
    return EnvSpec(env_cls, config_cls, tuple(variants))


_REGISTRY = plugins.Registry("env", "aac_jax.envs", _checked)
"""Name -> EnvSpec (:mod:`aac_jax.plugins`); the shipped envs register when ``aac_jax.envs`` loads."""


def register(name: str, env_cls, config_cls=None, variants: tuple | None = None, replace: bool = False) -> None:
    """Add an env under ``name``: its class, or ``module:ClassName`` / ``file.py:ClassName`` text imported
    on first use; ``config_cls`` and ``variants`` default to the class's ``config_class`` and
    ``variants``.  BadInput, naming what is missing, if it breaks the protocol."""
    if not isinstance(name, str) or not name:
        raise BadInput(f"an env name is a non-empty string, got {name!r}")
    options = {}
    if config_cls is not None:
        options["config_cls"] = config_cls
    if variants is not None:
        options["variants"] = tuple(variants)
    _REGISTRY.register(name, env_cls, replace=replace, **options)


def origin(name: str):
    """Where env ``name`` came from (shipped, ``register()``, an installed entry point), or None."""
    entry = _REGISTRY.entry(name)
    return entry.origin if entry else None


def unregister(name: str) -> None:
    """Remove an env registered by :func:`register` (a test's own, say)."""
    _REGISTRY.unregister(name)


def _file_entry(name: str):
    """``(absolute path, class name)`` of a ``path/file.py:ClassName`` env name, else None."""
    where, _, attr = name.rpartition(":") if isinstance(name, str) else ("", "", "")
    return (os.path.abspath(where), attr) if where.endswith(".py") else None


def portable_name(name: str) -> str:
    """``name`` as a saved run records it: a ``file.py:ClassName`` env by its file's absolute
    path, so the run loads from any working directory; other names unchanged."""
    entry = _file_entry(name)
    return f"{entry[0]}:{entry[1]}" if entry else name


def source_record(name: str):
    """``{"path", "sha256"}`` of a ``file.py:ClassName`` env's file (None for other names), saved
    beside a run so that loading it can tell when the file has changed since training."""
    entry = _file_entry(name)
    if entry is None or not os.path.isfile(entry[0]):
        return None
    return {"path": entry[0], "sha256": _sha256(entry[0])}


def check_source(record, where: str) -> None:
    """Warn (once per call) when the env file a run was trained with has changed since."""
    if not record or not os.path.isfile(record.get("path", "")):
        return
    if _sha256(record["path"]) != record.get("sha256"):
        warnings.warn(
            f"{where}: the env file {record['path']} has changed since this run was trained "
            "(its SHA-256 differs); the saved weights may not fit the env it now defines",
            stacklevel=3,
        )


def _sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def spec(name: str) -> EnvSpec:
    """The registered env ``name``, importing a lazy one on first use; a name of the form
    ``module:ClassName`` or ``path/file.py:ClassName`` is imported and registered under itself."""
    if isinstance(name, str) and name not in _REGISTRY and plugins.is_reference(name):
        register(name, plugins.resolve(name, "env"))
    try:
        return _REGISTRY.get(name)
    except (KeyError, TypeError):
        raise BadInput(
            f"unknown env {name!r}; valid envs: {', '.join(names())} (or module:ClassName, path/file.py:ClassName)"
        ) from None


def names() -> list[str]:
    """The registered env names, installed plug-ins included."""
    return sorted(_REGISTRY.names())


def variants(name: str) -> tuple:
    """The variants of env ``name``; the first is the default."""
    return spec(name).variants


def check_built(env) -> None:
    """The protocol's checks on a built env: sizes and the control step."""
    problems = []
    for size in SIZES:
        value = getattr(env, size, None)
        if not (isinstance(value, Integral) and not isinstance(value, bool) and value >= 1):
            problems.append(f"{size} must be a positive integer, got {value!r}")
    dt = getattr(env, "dt", None)
    if not (isinstance(dt, Real) and math.isfinite(dt) and dt > 0):
        problems.append(f"dt must be a positive number, got {dt!r}")
    if problems:
        raise BadInput(f"env {env.name!r} does not follow the GoalEnv protocol: " + "; ".join(problems))


def _shape_text(x) -> str:
    return f"{getattr(x, 'dtype', type(x).__name__)}{list(getattr(x, 'shape', ()))}"


def _vector_problem(hook: str, what: str, x, size: int) -> list[str]:
    import jax.numpy as jnp

    if not hasattr(x, "shape") or tuple(x.shape) != (size,) or not jnp.issubdtype(x.dtype, jnp.floating):
        return [f"{hook} returns {what} of {_shape_text(x)}, but the env declares a float vector of {size}"]
    return []


def _pair(hook: str, out, names: tuple) -> tuple:
    if not (isinstance(out, tuple) and len(out) == 2):
        raise BadInput(f"{hook} must return a pair ({', '.join(names)}), got {type(out).__name__}")
    return out


def hook_problems(env) -> list[str]:
    """What the env's physics hooks return that does not fit its declared sizes, found by
    tracing them abstractly (``jax.eval_shape``: nothing runs); empty when nothing."""
    import jax
    import jax.numpy as jnp

    problems = []
    key = jax.ShapeDtypeStruct((2,), jnp.uint32)
    sampled = jax.eval_shape(lambda k: _pair("_sample_initial(key)", env._sample_initial(k), ("data", "goal")), key)
    evaluated = jax.eval_shape(lambda: _pair("_eval_initial(index)", env._eval_initial(jnp.int32(0)), ("data", "goal")))
    data = sampled[0]
    problems += _vector_problem("_sample_initial(key)", "a desired goal", sampled[1], env.goal_size)
    problems += _vector_problem("_eval_initial(index)", "a desired goal", evaluated[1], env.goal_size)
    if jax.tree.structure(evaluated[0]) != jax.tree.structure(data) or any(
        a.shape != b.shape or a.dtype != b.dtype for a, b in zip(jax.tree.leaves(evaluated[0]), jax.tree.leaves(data))
    ):
        problems.append("_eval_initial(index) returns a physics state unlike _sample_initial(key)'s")
    observed = jax.eval_shape(
        lambda d: _pair("_observe(data)", env._observe(d), ("observation", "achieved_goal")), data
    )
    problems += _vector_problem("_observe(data)", "an observation", observed[0], env.observation_size)
    problems += _vector_problem("_observe(data)", "an achieved goal", observed[1], env.goal_size)
    action = jax.ShapeDtypeStruct((env.action_size,), jnp.float32)
    stepped = jax.eval_shape(env._physics_step, data, action)
    if jax.tree.structure(stepped) != jax.tree.structure(data) or any(
        a.shape != b.shape or a.dtype != b.dtype for a, b in zip(jax.tree.leaves(stepped), jax.tree.leaves(data))
    ):
        problems.append("_physics_step(data, action) returns a physics state unlike the one it was given")
    return problems


def check_hooks(env) -> None:
    """BadInput naming each hook whose outputs do not fit the env's declared sizes."""
    try:
        problems = hook_problems(env)
    except BadInput as err:
        problems = [str(err)]
    except Exception as err:  # a hook that cannot even be traced: its own error, on one line
        text = " ".join(str(err).split())[:300]
        problems = [f"a physics hook fails when traced ({type(err).__name__}: {text})"]
    if problems:
        raise BadInput(f"env {env.name!r} does not follow the GoalEnv protocol: " + "; ".join(problems))


def _shipped(env_cls) -> bool:
    """The package's own envs, whose hooks their own tests check (tracing them at every make would cost seconds)."""
    return env_cls.__module__.startswith("aac_jax.envs.")


def make(name: str, variant: str | None = None, **overrides) -> GoalEnv:
    """Build env ``name`` (``variant``: default the first, "paper" for the shipped envs) with config overrides."""
    env_cls, config_cls, valid = spec(name)
    variant = valid[0] if variant is None else variant
    if variant not in valid:
        raise BadInput(f"unknown variant {variant!r} for env {name!r}; valid variants: {', '.join(valid)}")
    if "variant" in {f.name for f in dataclasses.fields(config_cls)}:
        overrides = dict(overrides, variant=variant)
    config = config_with_overrides(config_cls, name, overrides)
    ranges, choices = getattr(env_cls, "config_ranges", {}), getattr(env_cls, "config_choices", {})
    if not _shipped(env_cls) and (ranges or choices):
        # the ranges an env declares are what its --help lists: enforced here for every env (the shipped
        # ones check theirs in their own constructors), the declared fields alone
        validation.validate(name, config, ranges, choices, only=set(ranges) | set(choices))
    env = env_cls(config)
    check_built(env)
    if not _shipped(env_cls):
        check_hooks(env)
    return env
