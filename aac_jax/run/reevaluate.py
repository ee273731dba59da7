"""Evaluating saved weights under any advisers, without training (``aac-jax eval``)."""

from __future__ import annotations

import dataclasses
import os

import jax
import numpy as np

from aac_jax.advising import adviser as adviser_lib
from aac_jax.advising.specs import spec_of
from aac_jax.core import evaluate as eval_lib
from aac_jax.files import field, read_json
from aac_jax.run import checkpoint


def run_dirs(path: str) -> list[str]:
    """The run directories under ``path``: itself (``aac-jax train``) or one per env (``aac-jax sweep``)."""
    config = os.path.join(path, checkpoint.CONFIG_FILE)
    if not os.path.isfile(config):
        raise checkpoint.CheckpointError(f"no {checkpoint.CONFIG_FILE} in {path!r}: not an aac-jax run directory")
    meta = read_json(config, "run config")
    if isinstance(meta, dict) and "train_config" in meta:
        return [path]
    if isinstance(meta, dict) and "spec" in meta:
        if isinstance(meta.get("train_configs"), dict):  # one folder per (env, agent) program
            return [os.path.join(path, group) for group in meta["train_configs"]]
        return [os.path.join(path, env) for env in field(meta["spec"], "envs", config, "sweep config")]
    raise checkpoint.CheckpointError(f"{config} is neither a training run's nor a sweep's config")


def _label(run, config) -> str:
    """A row's runs: the agent, its HER setting and training adviser (a sweep cell's own, or the train run's)."""
    from aac_jax import agents

    if isinstance(run, dict):  # a sweep cell
        return f"{agents.run_label(config.algo, run['her'])}, train {spec_of(run['train_adviser']).label}"
    return f"{agents.run_label(config.algo, config.her)}, train {spec_of(config.hyper.train_adviser).label}"


def evaluation_env(program, env_set=(), perturbation=None):
    """The env of a saved run, with evaluation-time config changes (``env_set``: (field, value)
    pairs over the run's own overrides) and a :class:`envs.perturbed.Perturbation`, if any."""
    from aac_jax import envs
    from aac_jax.envs import perturbed

    env = program.env
    if env_set:
        config = program.config
        env = envs.make(config.env, variant=config.variant, **{**dict(config.env_overrides), **dict(env_set)})
    return perturbed.perturbed(env, perturbation)


def evaluate_actors(program, actors, advisers, env=None):
    """EvalMetrics of (runs, advisers, episodes): every actor of a run axis under the stacked
    ``advisers``, on ``env`` (default the program's) with the run's evaluation settings."""
    config = program.config

    def one(params):
        return eval_lib.evaluate(
            env or program.env,
            program.agent.policy(params),
            advisers,
            config.eval_horizon,
            config.steady_state_window,
            config.settle_band,
        )

    return jax.jit(jax.vmap(one))(actors)


def evaluate_dir(run_dir: str, gains: list, env_set=(), perturbation=None) -> list[dict]:
    """Every saved run x adviser on the env's evaluation episodes; rows grouped over seeds.

    ``env_set`` and ``perturbation`` change the env at evaluation time only (robustness)."""
    program, runs, actors = checkpoint.load_actors(run_dir)
    config = program.config
    env = evaluation_env(program, env_set, perturbation)
    metrics = evaluate_actors(program, actors, adviser_lib.stack(adviser_lib.build_all(gains)), env)
    per_run = {k: np.asarray(getattr(metrics, k)).mean(-1) for k in eval_lib.METRICS}
    rows = []
    labels = [_label(r, config) for r in runs]
    for label in dict.fromkeys(labels):
        index = [i for i, lab in enumerate(labels) if lab == label]
        for a, g in enumerate(gains):
            row = {
                "run_dir": run_dir,
                "env": config.env,
                "runs": label,
                "count": len(index),
                "eval_adviser": list(spec_of(g)),
                "eval_label": spec_of(g).label,
                "env_set": [list(kv) for kv in env_set],
                "perturbation": None if perturbation is None else dataclasses.asdict(perturbation),
            }
            for k in eval_lib.METRICS:
                values = per_run[k][index, a]
                row[k] = {"mean": float(values.mean()), "std": float(values.std()), "per_run": values.tolist()}
            rows.append(row)
    return rows


def format_rows(rows: list[dict]) -> str:
    head = (
        "env",
        "runs",
        "n",
        "evaluation adviser",
        "steady-state err (sound)",
        "final err (authors)",
        "success",
        "return",
    )
    table = [head]
    for r in rows:
        f = lambda k, p=4: f"{r[k]['mean']:.{p}f} ± {r[k]['std']:.{p}f}"  # noqa: E731
        table.append(
            (
                r["env"],
                r["runs"],
                str(r["count"]),
                r["eval_label"],
                f("steady_state_error"),
                f("final_error"),
                f("success_rate", 2),
                f("episode_return", 1),
            )
        )
    widths = [max(len(row[i]) for row in table) for i in range(len(head))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in table)
