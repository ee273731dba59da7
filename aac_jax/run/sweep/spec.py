"""Experiment sweeps: a versioned spec file, grouped so each env is one vmapped program.

A spec (TOML, in ``experiments/``) names every setting::

    name = "paper"
    envs = ["mass_spring_damper", "robot_arm", "quadcopter"]
    algos = ["sac"]                               # the agents (default: SAC alone)
    seeds = [1, 2, 3, 4, 5]
    her = ["none", "future"]                      # SAC and SAC+HER
    train_advisers = [[1, 0, 0, 0.1], [1.3, 0.01, 0.01, 0.1]]
    eval_advisers = [[1, 0, 0, 0.1], [1.3, 0.1, 0.1, 0.1]]
    [train]                                       # TrainConfig fields for every env
    total_steps = 51000
    [env.quadcopter]                              # per-env TrainConfig fields
    eval_horizon = 1000

Per env and agent (a *group*), every (HER setting, training adviser, seed) cell trains in
one jitted, vmapped program: HER on/off is the traced relabel probability (0 for "none"),
the training adviser a traced PID; every evaluation adviser is evaluated on the same
weights after every episode.  No cell is trained twice.  A group's folder is a safe slug of
its env (the registered name itself; ``file-Class`` for an env given as ``path/file.py:Class``),
or ``<slug>-<algo>`` when the spec names several agents, so nothing a sweep writes leaves its
output folder whatever string named the env.

The questions its report answers are the spec's own ``[[claims]]`` (:mod:`aac_jax.run.sweep.claims`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import tomllib
from typing import NamedTuple

from aac_jax import agents as agents_lib
from aac_jax import envs as envs_lib
from aac_jax.advising.specs import Gains, spec_of
from aac_jax.core import config as config_lib
from aac_jax.errors import BadInput
from aac_jax.run.sweep import claims as claims_lib

SWEEP_HER = ("none", "future")


FINAL_EVALUATIONS = 5
"""The default K: a run's final metric is the mean over its last K evaluations."""


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """One sweep, as read from its spec file."""

    name: str
    """Name of the sweep; outputs go to runs/<name>/ by default."""
    envs: tuple
    """Registered env names, each trained as its own program."""
    seeds: tuple
    """Seed numbers of every cell."""
    algos: tuple = ("sac",)
    """The agents (``TrainConfig.algo``), each trained as its own program per env."""
    her: tuple = SWEEP_HER
    """HER settings: "none" (SAC) and/or "future" (SAC+HER, k = her_k)."""
    train_advisers: tuple = ((1.0, 0.0, 0.0, 0.1),)
    """(Kp, Ki, Kd, T) of each training adviser."""
    eval_advisers: tuple = ((1.0, 0.0, 0.0, 0.1),)
    """(Kp, Ki, Kd, T) of each evaluation adviser, all evaluated on every cell's weights."""
    train: tuple = ()
    """TrainConfig fields for every env, as ((field, value), ...)."""
    per_env: tuple = ()
    """Per-env TrainConfig fields, as ((env, ((field, value), ...)), ...)."""
    description: str = ""
    """What the sweep is for."""
    final_evaluations: int = FINAL_EVALUATIONS
    """A run's final metric is the mean over its last this many evaluations (>= 1; fewer when the run
    has fewer). Short runs whose first evaluations come before any learning want 1."""
    claims: tuple = ()
    """The questions the report answers (:class:`~aac_jax.run.sweep.claims.Claim`); none: the default one."""


class Group(NamedTuple):
    """One compiled program of a sweep: an env and an agent."""

    name: str
    """Its folder and key: the env, or ``<env>-<algo>`` when the spec names several agents."""
    env: str
    algo: str


_SAFE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


def env_slug(env: str) -> str:
    """A folder name for the env ``env``: a registered name as it is, where it is a safe file name;
    ``path/file.py:Class`` as ``file-Class``, ``module:Class`` as ``module-Class``; anything else
    with every unsafe character replaced."""
    if _SAFE.match(env):
        return env
    where, _, attr = env.rpartition(":")
    if where:
        stem = os.path.splitext(os.path.basename(where))[0] if where.endswith(".py") else where
        env = f"{stem}-{attr}"
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", env).strip("-.") or "env"
    return slug if _SAFE.match(slug) else "env-" + slug


def env_slugs(envs) -> dict:
    """``{env: folder name}`` for the envs of one sweep, distinct: envs whose slugs collide (two
    files of one name, say) each get a short hash of their full name."""
    slugs = {env: env_slug(env) for env in envs}
    counts = {}
    for slug in slugs.values():
        counts[slug] = counts.get(slug, 0) + 1
    return {
        env: slug if counts[slug] == 1 else f"{slug}-{hashlib.sha256(env.encode()).hexdigest()[:8]}"
        for env, slug in slugs.items()
    }


def groups(spec: SweepSpec) -> list[Group]:
    """Every (env, agent) program, env-major."""
    several = len(spec.algos) > 1
    slugs = env_slugs(spec.envs)
    return [
        Group(f"{slugs[env]}-{algo}" if several else slugs[env], env, algo) for env in spec.envs for algo in spec.algos
    ]


class Cell(NamedTuple):
    """One run of a sweep: its HER setting, training adviser and seed."""

    her: str
    train_adviser: Gains
    seed: int


def resolve_path(path: str) -> str:
    """``experiments/paper`` or ``experiments/paper.toml`` -> the spec file."""
    for candidate in (path, path + ".toml"):
        if os.path.isfile(candidate):
            return candidate
    raise BadInput(f"no sweep spec at {path!r} (nor {path + '.toml'!r})")


def load_spec(path: str) -> SweepSpec:
    """Read and validate a spec file; errors are BadInput with the offending key named."""
    path = resolve_path(path)
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except tomllib.TOMLDecodeError as err:
        raise BadInput(f"{path}: not valid TOML: {err}") from None
    except UnicodeDecodeError:
        raise BadInput(f"{path}: not valid TOML (not UTF-8 text)") from None
    except OSError as err:
        raise BadInput(f"{path}: cannot read this sweep spec ({err.strerror or err})") from None
    known = {f.name for f in dataclasses.fields(SweepSpec)} | {"env", "claims_file"}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise BadInput(f"{path}: unknown keys {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
    for key in ("name", "envs", "seeds"):
        if key not in raw:
            raise BadInput(f"{path}: missing {key!r}")
    for key in ("envs", "algos", "seeds", "her", "train_advisers", "eval_advisers"):
        if key in raw and not isinstance(raw[key], list):
            example = {"train_advisers": " (e.g. [[1, 0, 0, 0.1]])", "eval_advisers": " (e.g. [[1, 0, 0, 0.1]])"}
            raise BadInput(f"{path}: {key} must be a list{example.get(key, '')}, got {raw[key]!r}")
    per_env = raw.pop("env", {})
    claims = claims_lib.of(raw.pop("claims", []), path)
    if "claims_file" in raw:
        claims += claims_lib.from_file(raw.pop("claims_file"), path)
    spec = SweepSpec(
        **{k: config_lib.tuplify(v) for k, v in raw.items()}, per_env=config_lib.tuplify(per_env), claims=claims
    )
    validate(spec)
    return spec


def from_dict(data: dict, where: str) -> SweepSpec:
    """The spec a sweep's ``config.json`` saved (:func:`spec_to_dict`)."""
    data = dict(data)
    claims = claims_lib.of(data.pop("claims", []), where)
    return SweepSpec(**{k: config_lib.tuplify(v) for k, v in data.items()}, claims=claims)


def where(spec: SweepSpec, env: str, algo: str) -> str:
    """How messages name one group of a sweep: the env, with the agent when the spec names several."""
    return env if len(spec.algos) == 1 else f"{env}, {algo}"


def validate(spec: SweepSpec, configs: bool = True) -> None:
    """BadInput on any bad field of the spec and, with ``configs``, on any group's TrainConfig
    (``make_train`` checks those too, so ``run_sweep`` asks for the spec's own fields alone)."""

    def need(cond, msg):
        if not cond:
            raise BadInput(f"sweep {spec.name!r}: {msg}")

    need(spec.envs, "envs must name at least one env")
    need(
        spec.algos and len(set(spec.algos)) == len(spec.algos) and set(spec.algos) <= set(agents_lib.names()),
        f"algos must be distinct agents among {', '.join(agents_lib.names())}, got {list(spec.algos)}",
    )
    need("algo" not in dict(spec.train), "choose the agents with algos = [...], not algo in [train]")
    for env in spec.envs:
        try:
            envs_lib.spec(env)  # a registered name, or a module:ClassName imported and registered now
        except ValueError as err:
            need(False, str(err))
    need(
        spec.seeds
        and len(set(spec.seeds)) == len(spec.seeds)
        and all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**32 for s in spec.seeds),
        f"seeds must be distinct integers in [0, 2^32), got {list(spec.seeds)}",
    )
    need(spec.her and set(spec.her) <= set(SWEEP_HER), f"her must be among {SWEEP_HER}, got {list(spec.her)}")
    need(spec.train_advisers and spec.eval_advisers, "needs at least one training and one evaluation adviser")
    for field in ("her", "train_advisers", "eval_advisers"):
        values = list(getattr(spec, field))
        repeated = sorted({repr(v) for v in values if values.count(v) > 1})
        need(not repeated, f"{field} must be distinct (a repeat would train or evaluate the same cell twice), "
             f"got {', '.join(repeated)} more than once")  # fmt: skip
    need(
        isinstance(spec.final_evaluations, int)
        and not isinstance(spec.final_evaluations, bool)
        and spec.final_evaluations >= 1,
        f"final_evaluations must be an integer >= 1, got {spec.final_evaluations!r}",
    )
    for env, _ in spec.per_env:
        need(env in spec.envs, f"[env.{env}] names an env that is not in envs")
    need(len(set(spec.envs)) == len(spec.envs), f"envs must be distinct, got {list(spec.envs)}")
    need(all(isinstance(c, claims_lib.Claim) for c in spec.claims), "claims must be Claim records")
    for group in groups(spec) if configs else ():
        config = program_config(spec, group.env, group.algo)
        try:
            config_lib.validate(config)
        except ValueError as err:
            raise BadInput(f"sweep {spec.name!r}, env {where(spec, group.env, group.algo)}: {err}") from None


def cells(spec: SweepSpec) -> list[Cell]:
    """Every (HER, training adviser, seed) cell, in the order of the program's batch axis."""
    return [Cell(h, spec_of(g), int(s)) for h in spec.her for g in spec.train_advisers for s in spec.seeds]


def program_config(spec: SweepSpec, env: str, algo: str = "sac") -> config_lib.TrainConfig:
    """The static config shared by every cell of ``env`` and agent ``algo``: HER "future" (a relabel
    probability of 0 is the agent without HER); checked by :func:`validate` (``load_spec``) and by
    ``make_train``, not here."""
    fields = dict(spec.train, algo=algo)
    fields.update(dict(dict(spec.per_env).get(env, ())))
    hyper_fields = dict(fields.pop("hyper", ()))
    for given, cls, table in ((fields, config_lib.TrainConfig, "[train]"), (hyper_fields, config_lib.Hyperparameters,
                                                                             "[train.hyper]")):  # fmt: skip
        valid = {f.name for f in dataclasses.fields(cls)} - {"env", "her", "algo", "eval_advisers"}
        unknown = sorted(set(given) - valid - {"algo"})
        if unknown:
            raise BadInput(f"sweep {spec.name!r}, env {where(spec, env, algo)}: unknown {table} key(s) {unknown}; "
                           f"valid keys: {', '.join(sorted(valid))}")  # fmt: skip
    try:
        hyper = config_lib.Hyperparameters(eval_advisers=tuple(spec_of(g) for g in spec.eval_advisers), **hyper_fields)
        config = config_lib.TrainConfig(env=env, her="future", hyper=hyper, **fields)
    except (TypeError, ValueError) as err:
        raise BadInput(f"sweep {spec.name!r}, env {where(spec, env, algo)}: {err}") from None
    return config


def batch(spec: SweepSpec, config: config_lib.TrainConfig):
    """(keys, stacked HParams) over :func:`cells`, for ``jax.vmap(program.init)``."""
    import jax
    import jax.numpy as jnp

    items, keys = [], []
    every_adviser = tuple(spec.train_advisers) + tuple(spec.eval_advisers)
    for cell in cells(spec):
        relabel = 0.0 if cell.her == "none" else config_lib.relabel_probability(config)
        hyper = dataclasses.replace(config.hyper, train_adviser=cell.train_adviser, her_relabel_prob=relabel)
        items.append(config_lib.traced_hparams(config, hyper, batch_with=every_adviser))
        keys.append(jax.random.PRNGKey(cell.seed))
    return jnp.stack(keys), config_lib.stack_hparams(items)


def spec_to_dict(spec: SweepSpec) -> dict:
    """A JSON-ready dict of the spec."""
    return dataclasses.asdict(spec)
