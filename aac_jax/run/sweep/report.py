"""RESULTS.md, results.json and curves.png of a sweep, computed from its metrics only.

A *strategy* is a (training adviser, evaluation adviser) pair; with the paper's two
advisers they are its four: no adviser, evaluate adviser, train adviser, train +
evaluate adviser.  The *algorithm* is SAC (HER none) or SAC+HER (future).  The claim
checked per env and algorithm is the paper's: some adviser strategy cuts the final
steady-state error (the sound metric) by at least half against no adviser, without
a lower return.
"""

from __future__ import annotations

import json
import os

import numpy as np

from aac_jax.core import config as config_lib
from aac_jax.core.gains import Gains, spec_of
from aac_jax.errors import BadInput
from aac_jax.files import field, read_json

ALGORITHMS = {"none": "SAC", "future": "SAC+HER"}
CLAIM_REDUCTION = 0.5


def strategy_name(train_gains, eval_gains) -> str:
    trained, evaluated = not spec_of(train_gains).is_identity, not spec_of(eval_gains).is_identity
    name = {
        (False, False): "no adviser",
        (False, True): "evaluate adviser",
        (True, False): "train adviser",
        (True, True): "train + evaluate adviser",
    }[(trained, evaluated)]
    return f"{name} [train {spec_of(train_gains).label}, eval {spec_of(eval_gains).label}]"


HALVED = 0.5
"""A seed counts as helped when a strategy leaves at most this fraction of no adviser's error."""


def same_adviser(a, b) -> bool:
    """One training strategy: PIDs of equal (Kp, Ki, Kd) (T aside), or equal specs of another kind."""
    a, b = spec_of(a), spec_of(b)
    if isinstance(a, Gains) and isinstance(b, Gains):
        return tuple(a[:3]) == tuple(b[:3])
    return a == b


def _stats(values) -> dict:
    values = np.asarray(values, np.float64)
    return {
        "mean": float(np.mean(values)),
        "std": float(np.std(values)),
        "median": float(np.median(values)),
        "per_seed": values.tolist(),
    }


def seeds_halved(row: dict, baseline: dict) -> int:
    """Seeds on which ``row``'s steady-state error is at most half of ``baseline``'s on the same seed."""
    base = dict(zip(baseline["seeds"], baseline["steady_state_error"]["per_seed"]))
    return int(sum(v <= HALVED * base[s] for s, v in zip(row["seeds"], row["steady_state_error"]["per_seed"])))


def table(spec, cells, arrays: dict) -> list[dict]:
    """One row per env x algorithm x strategy: last-episode metrics, mean and std over seeds."""
    rows = []
    for env in spec.envs:
        a = arrays[env]
        for her in spec.her:
            baseline = None
            for train_gains in spec.train_advisers:
                index = [i for i, c in enumerate(cells) if c.her == her and same_adviser(c.train_adviser, train_gains)]
                for e, eval_gains in enumerate(spec.eval_advisers):
                    last = lambda k: np.mean(a["eval_" + k][index, -1, e], axis=-1)  # noqa: E731  (seeds,)
                    row = {
                        "env": env,
                        "algorithm": ALGORITHMS[her],
                        "strategy": strategy_name(train_gains, eval_gains),
                        "train_adviser": list(train_gains),
                        "eval_adviser": list(eval_gains),
                        "seeds": [cells[i].seed for i in index],
                        "steady_state_error": _stats(last("steady_state_error")),
                        "final_error": _stats(last("final_error")),
                        "success_rate": _stats(last("success_rate")),
                        "episode_return": _stats(last("episode_return")),
                    }
                    if spec_of(train_gains).is_identity and spec_of(eval_gains).is_identity:
                        baseline = row
                    rows.append(row)
            for row in rows:
                if row["env"] == env and row["algorithm"] == ALGORITHMS[her] and baseline is not None:
                    for k in ("steady_state_error", "final_error"):
                        row[k + "_reduction"] = 1.0 - row[k]["mean"] / max(baseline[k]["mean"], 1e-12)
                    if row is not baseline:
                        row["seeds_halved"] = seeds_halved(row, baseline)
    return rows


def claims(rows: list[dict]) -> list[dict]:
    verdicts = []
    for env in dict.fromkeys(r["env"] for r in rows):
        for algorithm in dict.fromkeys(r["algorithm"] for r in rows if r["env"] == env):
            group = [r for r in rows if r["env"] == env and r["algorithm"] == algorithm]
            base = next((r for r in group if r["strategy"].startswith("no adviser")), None)
            advised = [r for r in group if r is not base]
            if base is None or not advised:
                continue
            best = max(advised, key=lambda r: r["steady_state_error_reduction"])
            held = (
                best["steady_state_error_reduction"] >= CLAIM_REDUCTION
                and best["episode_return"]["mean"] >= base["episode_return"]["mean"]
            )
            verdicts.append(
                {
                    "env": env,
                    "algorithm": algorithm,
                    "held": bool(held),
                    "best": best["strategy"],
                    "reduction": best["steady_state_error_reduction"],
                    "return_change": best["episode_return"]["mean"] - base["episode_return"]["mean"],
                }
            )
    return verdicts


def _pm(stat, digits=4) -> str:
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def _wall_time_line(meta) -> str:
    per_env = ", ".join(
        f"{e} {d['wall_s']:.1f} s (compile {d['compile_s']:.1f} s"
        + (f", on {d['device']}" if d.get("device") else "")
        + ")"
        for e, d in meta.get("per_env", {}).items()
    )
    wall = meta.get("wall_time_s", float("nan"))
    if meta.get("resumed"):
        return (
            f"- Wall time: {wall:.1f} s in the invocation that finished it (a resumed one: envs finished "
            f"before the interruption are not in it), compile included; per env: {per_env}"
        )
    return f"- Wall time: {wall:.1f} s in all, compile included; per env: {per_env}"


def markdown(spec, rows, verdicts, meta) -> str:
    lines = [
        f"# Results of sweep `{spec.name}`",
        "",
        spec.description.strip(),
        "",
        f"- Command: `{meta.get('command') or 'aac-jax sweep'}`",
        f"- Device{' of the invocation that finished it' if meta.get('resumed') else ''}: "
        f"{meta.get('device')} ({meta.get('platform')}), jax {meta.get('jax_version')}",
        _wall_time_line(meta),
        f"- Seeds {', '.join(map(str, spec.seeds))}; last evaluation of every run (fixed horizon, deterministic "
        "policy). Steady-state error, sound: mean error over the last N steps; authors': the error at the "
        "step their episode would end. Median: over seeds; seeds halved: seeds on which the strategy left at "
        "most half of no adviser's error on the same seed.",
        "",
        "## Did the paper's claim hold?",
        "",
        f"Claim: some adviser strategy cuts the sound steady-state error by at least "
        f"{CLAIM_REDUCTION:.0%} against no adviser, without a lower return.",
        "",
    ]
    for v in verdicts:
        lines.append(
            f"- **{v['env']}, {v['algorithm']}: {'held' if v['held'] else 'did not hold'}.** Best: "
            f"{v['best']}: sound steady-state error {1 - v['reduction']:.2f}x that of no adviser, "
            f"return {v['return_change']:+.1f}."
        )
    lines += [
        "",
        "## Final table",
        "",
        "| env | algorithm | strategy | steady-state error (sound) | median | seeds halved | reduction vs no "
        "adviser | final error (authors) | reduction vs no adviser | success | return |",
        "|---|---|---|---|---:|---:|---:|---|---:|---|---|",
    ]
    for r in rows:
        red = lambda k: f"{r[k + '_reduction']:+.0%}" if k + "_reduction" in r else ""  # noqa: E731
        halved = f"{r['seeds_halved']}/{len(r['seeds'])}" if "seeds_halved" in r else ""
        lines.append(
            f"| {r['env']} | {r['algorithm']} | {r['strategy']} | {_pm(r['steady_state_error'])} | "
            f"{r['steady_state_error']['median']:.4f} | {halved} | "
            f"{red('steady_state_error')} | {_pm(r['final_error'])} | {red('final_error')} | "
            f"{_pm(r['success_rate'], 2)} | {_pm(r['episode_return'], 1)} |"
        )
    lines += [
        "",
        "Figures: `curves.png` (error and return against episode, per env and algorithm), "
        "`pid_response.png` (the paper's error model under stable, marginal and unstable PID gains)"
        + (
            ", `fake_goals.png` (a trained actor's trajectory and the adviser's fake goals)"
            if "mass_spring_damper" in spec.envs
            else ""
        )
        + ".",
    ]
    return "\n".join(lines) + "\n"


def write(directory: str, spec, cells, arrays: dict, meta: dict) -> str:
    rows = table(spec, cells, arrays)
    verdicts = claims(rows)
    with open(os.path.join(directory, "results.json"), "w") as f:
        json.dump({"rows": rows, "claims": verdicts}, f, indent=2)
    curves(os.path.join(directory, "curves.png"), spec, cells, arrays)
    from aac_jax.design import figures

    figures.pid_error_response(os.path.join(directory, "pid_response.png"))
    path = os.path.join(directory, "RESULTS.md")
    with open(path, "w") as f:
        f.write(markdown(spec, rows, verdicts, meta))
    return path


def regenerate(directory: str) -> str:
    """Rewrite RESULTS.md, results.json and curves.png of a finished sweep from its saved files alone."""
    from aac_jax.run.sweep import spec as sweep_lib

    path = os.path.join(directory, "config.json")
    meta = read_json(path, "sweep config")
    try:
        spec = sweep_lib.SweepSpec(**{k: config_lib.tuplify(v) for k, v in field(meta, "spec", path).items()})
        cells = [sweep_lib.Cell(c["her"], spec_of(c["train_adviser"]), c["seed"]) for c in field(meta, "cells", path)]
    except (TypeError, KeyError, AttributeError) as err:
        raise BadInput(f"{path}: this sweep config is damaged ({type(err).__name__}: {err})") from None
    arrays = {}
    for env in spec.envs:
        metrics_path = os.path.join(directory, env, "metrics.json")
        per_episode = field(read_json(metrics_path, "metrics file"), "eval_per_episode", metrics_path, "metrics file")
        try:
            arrays[env] = {"eval_" + k: np.asarray(v, np.float64) for k, v in per_episode.items()}
        except (TypeError, ValueError, AttributeError) as err:
            raise BadInput(f"{metrics_path}: this metrics file is damaged ({type(err).__name__})") from None
    return write(directory, spec, cells, arrays, meta)


def curves(path: str, spec, cells, arrays: dict) -> str:
    """Figure (a): per env x algorithm, steady-state error (log) and return against episode, one line per strategy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(env, her) for env in spec.envs for her in spec.her]
    fig, axes = plt.subplots(2, len(panels), figsize=(4.2 * len(panels), 7), squeeze=False)
    for p, (env, her) in enumerate(panels):
        a = arrays[env]
        episodes = np.arange(1, a["eval_steady_state_error"].shape[1] + 1)
        for train_gains in spec.train_advisers:
            index = [
                i for i, c in enumerate(cells) if c.her == her and tuple(c.train_adviser[:3]) == tuple(train_gains[:3])
            ]
            for e, eval_gains in enumerate(spec.eval_advisers):
                label = strategy_name(train_gains, eval_gains).split(" [")[0]
                for row, key in ((0, "steady_state_error"), (1, "episode_return")):
                    per_seed = np.mean(a["eval_" + key][index, :, e], axis=-1)
                    mean, std = per_seed.mean(0), per_seed.std(0)
                    (line,) = axes[row, p].plot(episodes, mean, label=label)
                    low = np.maximum(mean - std, mean * 0.1) if row == 0 else mean - std
                    axes[row, p].fill_between(episodes, low, mean + std, color=line.get_color(), alpha=0.15)
        axes[0, p].set_title(f"{env}, {ALGORITHMS[her]}", fontsize=10)
        if np.any(np.asarray(a["eval_steady_state_error"]) > 0):
            axes[0, p].set_yscale("log")
        axes[0, p].set_ylabel("steady-state error")
        axes[1, p].set_ylabel("return")
        axes[1, p].set_xlabel("episode")
        for ax in axes[:, p]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
