"""Advisers compared on saved weights, tuned on one draw of episodes and quoted on another.

For every env of a finished sweep (by default the GPU rerun of the paper sweep, committed
under ``results/beyond/sweeps/paper``) and every trained actor in it (5 seeds x SAC / SAC+HER x
both training advisers = 20 actors per env):

1. A tuning set and a disjoint validation set of episodes are drawn from the env's own reset
   distribution with their own seeds (``aac_jax.run.saved.episode_set``).
2. Every candidate adviser runs on the tuning set, on every actor: a grid of fixed PIDs and a
   grid of adaptive PIDs (``AdaptiveGains``: the MIT rule on the integral gain, started from
   the paper's gains or from no adviser, over adaptation rates and bounds).  All candidates
   are one stacked batch of one adviser kind, so each env compiles one program.
3. The PID and the adaptive adviser with the lowest mean tuning-set steady-state error over
   all actors are chosen.
4. No adviser, the paper's PID (1.3, 0.1, 0.1), the chosen PID and the chosen adaptive adviser
   are quoted on the validation set: steady-state error, ITAE, overshoot, settling.
5. The error model of every actor is identified (``aac-jax stability``'s probe and fit) and
   saved; ``beyond_report.py`` judges each quoted PID on it (Routh-Hurwitz) against what the
   validation rollouts did.

Writes ``results/beyond/advisers.json`` and the markdown table ``results/beyond/ADVISERS.md``,
and puts the table into the README between its ``advisers`` markers.

    python experiments/beyond_advisers.py                      # all three envs (GPU: ~1 min)
    python experiments/beyond_advisers.py --envs mass_spring_damper --tune-episodes 3 ...
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import sys
import time
from typing import Optional

import numpy as np

from aac_jax.cli import parse_script, script_error
from aac_jax.files import read_json, replace_between, write_text
from aac_jax.reports.stats import mean_pm_std
from aac_jax.xla import cpu_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNS = os.path.join(ROOT, "results", "beyond", "sweeps", "paper")
OUT = os.path.join(ROOT, "results", "beyond")
README_BEGIN, README_END = "<!-- advisers:begin -->", "<!-- advisers:end -->"

PID_KP = (0.25, 0.5, 1.0, 1.3, 1.6, 2.0, 2.5, 3.0)
PID_KI = (0.0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.6, 3.2)
PID_KD = (0.0, 0.1, 0.3, 0.6, 1.2)
ADAPTIVE_STARTS = ((1.3, 0.1, 0.1), (1.0, 0.0, 0.0))
ADAPTIVE_RATES = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
ADAPTIVE_BOUNDS = (0.5, 2.0)
METRICS = ("steady_state_error", "itae", "overshoot", "unsettled")


def candidates():
    """Every adviser tried on the tuning set: the PID grid, then the adaptive grid (specs)."""
    from aac_jax.advising.specs import ADAPTIVE, AdaptiveGains, Gains

    pids = [Gains(kp, ki, kd) for kp in PID_KP for ki in PID_KI for kd in PID_KD]
    adaptive = [
        AdaptiveGains(ADAPTIVE, kp, ki, kd, 0.1, rate, bound)
        for kp, ki, kd in ADAPTIVE_STARTS
        for rate in ADAPTIVE_RATES
        for bound in ADAPTIVE_BOUNDS
    ]
    return pids, adaptive


def on_edge(gains) -> list[str]:
    """Where the chosen gains lie on the PID grid's edge (a grid too narrow): an upper edge, or Kp's
    lower one (Ki = 0 and Kd = 0 are the natural bounds of their axes, not edges of the grid)."""
    edges = []
    for name, value, axis in (("Kp", gains.kp, PID_KP), ("Ki", gains.ki, PID_KI), ("Kd", gains.kd, PID_KD)):
        if value == axis[-1]:
            edges.append(f"{name} = {value:g} (top)")
    if gains.kp == PID_KP[0]:
        edges.append(f"Kp = {gains.kp:g} (bottom)")
    return edges


def cell_label(cell: dict) -> str:
    from aac_jax.advising.specs import spec_of

    algorithm = "SAC+HER" if cell["her"] == "future" else "SAC"
    return f"{algorithm}, train {spec_of(cell['train_adviser']).label}, seed {cell['seed']}"


def compare_env(run_dir: str, args, validate_dir: str | None = None) -> dict:
    """Tune on every actor of one env folder of a sweep; validate and identify on the actors of
    ``validate_dir`` (the same env of a sweep of other seeds: held-out actors), or on the same
    actors' validation episodes when it is None."""
    import jax

    from aac_jax.advising import adviser as adviser_lib
    from aac_jax.advising.specs import PAPER_EVAL, Gains
    from aac_jax.design import stability as st
    from aac_jax.run import checkpoint, saved

    program, cells, actors = checkpoint.load_actors(run_dir)
    env, config = program.env, program.config
    held_out_cells = None
    if validate_dir is not None:  # checked before any work
        held_program, held_out_cells, held_actors = checkpoint.load_actors(validate_dir)
        if held_program.config.env != config.env or held_program.config.hidden_sizes != config.hidden_sizes:
            raise SystemExit(f"{validate_dir} is not a sweep of the same env and networks as {run_dir}")
        overlap = {c["seed"] for c in cells} & {c["seed"] for c in held_out_cells}
        if overlap:
            raise SystemExit(f"{validate_dir} shares seeds {sorted(overlap)} with {run_dir}: not held out")
    horizon = args.horizon or config.eval_horizon
    window = min(config.steady_state_window, horizon)
    count = len(cells)
    tuning = saved.episode_set(env, args.tune_seed, args.tune_episodes)
    validation = saved.episode_set(env, args.validation_seed, args.validation_episodes)
    search = st.make_gain_search(
        env, program.agent.policy, horizon, window, args.batch, config.settle_band, random_episodes=True
    )
    pids, adaptive = candidates()
    specs = pids + adaptive
    batch = adviser_lib.stack(adviser_lib.build_all(specs))
    per_cell = lambda c: jax.tree.map(lambda x: x[c], actors)  # noqa: E731

    start = time.perf_counter()
    tuned = []
    for c in range(count):
        metrics = search.advisers(per_cell(c), batch, tuning.keys)
        tuned.append(np.asarray(metrics.steady_state_error, np.float64))
        print(f"  {env.name}: tuning set, actor {c + 1}/{count} ({time.perf_counter() - start:.0f} s)", flush=True)
    tuned = np.stack(tuned)  # (actors, candidates)
    score = np.where(np.isfinite(tuned), tuned, np.inf).mean(0)
    best_pid = int(np.argmin(score[: len(pids)]))
    best_adaptive = len(pids) + int(np.argmin(score[len(pids) :]))

    quoted = {
        "none": Gains(1.0, 0.0, 0.0),
        "paper PID": PAPER_EVAL,
        "tuned PID": specs[best_pid],
        "tuned adaptive": specs[best_adaptive],
    }
    quoted_batch = adviser_lib.stack(adviser_lib.build_all(list(quoted.values())))

    def validate(actor_params, actor_count):
        val = {k: [] for k in METRICS}
        for c in range(actor_count):
            one = jax.tree.map(lambda x: x[c], actor_params)  # noqa: B023
            metrics = search.advisers(one, quoted_batch, validation.keys)
            for k in METRICS:
                val[k].append(np.asarray(getattr(metrics, k), np.float64))
        return {k: np.stack(v) for k, v in val.items()}  # (actors, quoted advisers)

    val_tuning_actors = validate(actors, count)
    if validate_dir is not None:
        val = validate(held_actors, len(held_out_cells))
        actors = held_actors
    else:
        val = val_tuning_actors
    print(f"  {env.name}: validation set done ({time.perf_counter() - start:.0f} s)", flush=True)

    # every actor's error model, probed in one vmapped program, fitted per actor
    models = st.identify_actors(program.agent.policy, actors, env, jax.random.PRNGKey(args.probe_seed))
    print(f"  {env.name}: models identified ({time.perf_counter() - start:.0f} s)", flush=True)

    return {
        "run_dir": os.path.relpath(run_dir, ROOT),
        "validated_on": os.path.relpath(validate_dir or run_dir, ROOT),
        "env": env.name,
        "tuning_actors": [cell_label(c) for c in cells],
        "actors": [cell_label(c) for c in (held_out_cells or cells)],
        "horizon": horizon,
        "window": window,
        "tuning_set": tuning.record(),
        "validation_set": validation.record(),
        "candidates": [list(s) for s in specs],
        "tuning_sse_mean": score.tolist(),
        "tuning_sse": tuned.tolist(),
        "chosen": {"tuned PID": list(specs[best_pid]), "tuned adaptive": list(specs[best_adaptive])},
        "tuned_pid_on_grid_edge": on_edge(specs[best_pid]),
        "quoted": {name: list(spec) for name, spec in quoted.items()},
        "labels": {name: spec.label for name, spec in quoted.items()},
        "validation": {k: v.tolist() for k, v in val.items()},
        "validation_on_tuning_actors": {k: v.tolist() for k, v in val_tuning_actors.items()},
        "models": [{"a0": m.a0.tolist(), "a1": m.a1.tolist(), "B": m.B.tolist(), "r2": m.r2.tolist()} for m in models],
        "wall_s": time.perf_counter() - start,
    }


def table(report: dict, key: str = "validation") -> str:
    """The markdown of the comparison: one row per env and quoted adviser, over all actors
    (``key``: the validation figures, or ``validation_on_tuning_actors``)."""
    lines = [
        "| env | adviser | steady-state error | median | actors halved vs none | ITAE | overshoot | unsettled |",
        "|---|---|---|---:|---:|---|---|---:|",
    ]
    for env in report["envs"]:
        figures = env.get(key, env["validation"])
        sse = np.asarray(figures["steady_state_error"])
        for a, name in enumerate(env["quoted"]):
            halved = int(np.sum(sse[:, a] <= 0.5 * sse[:, 0])) if a else "—"
            lines.append(
                f"| {env['env']} | {name}: {env['labels'][name]} | {mean_pm_std(sse[:, a])} | {np.median(sse[:, a]):.4f} | "
                f"{halved} | {mean_pm_std(np.asarray(figures['itae'])[:, a], 2)} | "
                f"{mean_pm_std(np.asarray(figures['overshoot'])[:, a], 3)} | "
                f"{np.mean(np.asarray(figures['unsettled'])[:, a]):.2f} |"
            )
    return "\n".join(lines)


def actor_seeds(labels: list) -> list[int]:
    """Each actor's training seed, from its label ("SAC, train none (1,0,0), seed 1001")."""
    return [int(re.search(r"seed (\d+)$", label).group(1)) for label in labels]


def intervals_table(report: dict) -> str:
    """Per env and quoted adviser, on the quoted actors' validation episodes: the mean error with its
    95 % bootstrap interval over seeds (a seed's actors, one per cell, resampled together), and its
    reduction against no adviser and against the paper's PID, paired by actor."""
    from aac_jax.reports import stats

    lines = [
        "| env | adviser | steady-state error, mean [95 % CI] | reduction vs none [95 % CI] | reduction vs the paper's PID [95 % CI] |",
        "|---|---|---:|---:|---:|",
    ]
    for env in report["envs"]:
        sse = np.asarray(env["validation"]["steady_state_error"], np.float64)
        names = list(env["quoted"])
        paper = names.index("paper PID") if "paper PID" in names else None
        seeds = actor_seeds(env["actors"])
        for a, name in enumerate(env["quoted"]):
            mean = stats.bootstrap_by_seed(stats.mean, seeds, sse[:, a])
            cells = [stats.interval_text(mean, ".4f")]
            for base in (0, paper):
                cells.append(
                    ""
                    if base is None or a <= base
                    else stats.interval_text(stats.bootstrap_by_seed(stats.reduction, seeds, sse[:, base], sse[:, a]))
                )
            lines.append(f"| {env['env']} | {name}: {env['labels'][name]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def markdown(report: dict) -> str:
    first = report["envs"][0]
    held_out = first.get("validated_on", first["run_dir"]) != first["run_dir"]
    return "\n".join(
        [
            "# Advisers on saved weights: tuned on one draw of episodes, quoted on another",
            "",
            f"Command: `{report['command']}`",
            "",
            f"Weights: every actor of `{os.path.dirname(first['run_dir'])}` (trained on "
            f"{report['device']}), {len(first['actors'])} actors per env (its seeds x SAC / SAC+HER x both training "
            f"advisers). Tuning set: {first['tuning_set']['episodes']} episodes (seed {first['tuning_set']['seed']}); "
            f"validation set: {first['validation_set']['episodes']} episodes (seed "
            f"{first['validation_set']['seed']}), both from each env's reset distribution. Candidates: "
            f"{len(PID_KP) * len(PID_KI) * len(PID_KD)} fixed PIDs (Kp {PID_KP}, Ki {PID_KI}, Kd {PID_KD}) and "
            f"{len(ADAPTIVE_STARTS) * len(ADAPTIVE_RATES) * len(ADAPTIVE_BOUNDS)} adaptive PIDs (starts "
            f"{ADAPTIVE_STARTS}, rates {ADAPTIVE_RATES}, Ki bounds {ADAPTIVE_BOUNDS}); the one of each with the "
            "lowest mean tuning-set error over all actors is quoted. Figures: validation set, mean ± std over "
            "actors; 'actors halved' counts the actors whose error the adviser at least halved against no adviser; "
            "'unsettled' is the fraction of (actor, episode) runs not inside the settling band at the end.",
            "",
            *held_out_lines(report),
            table(report),
            "",
            *(
                [
                    "With intervals, on the held-out actors (percentile bootstrap over seeds, each seed's actors "
                    "resampled together since they share it; the reductions paired by actor: 1 - mean error / the "
                    "other's mean error):",
                    "",
                    intervals_table(report),
                    "",
                ]
                if held_out
                else []
            ),
            "Tuned PID on the grid's edge: "
            + "; ".join(f"{e['env']}: {', '.join(e['tuned_pid_on_grid_edge']) or 'no'}" for e in report["envs"])
            + ".",
            "",
        ]
    )


def held_out_lines(report: dict) -> list[str]:
    """Where the quoted actors are not the tuning actors: which is which, and the tuning actors'
    own validation figures, to show how much choosing on the same actors flatters the gains."""
    first = report["envs"][0]
    if first.get("validated_on", first["run_dir"]) == first["run_dir"]:
        return []
    return [
        f"**Held-out actors.** Gains are chosen on the actors of `{os.path.dirname(first['run_dir'])}` "
        f"({len(first['tuning_actors'])} per env) and quoted below on the actors of "
        f"`{os.path.dirname(first['validated_on'])}` ({len(first['actors'])} per env, other seeds), on the "
        "validation episodes. The same advisers on the tuning actors' validation episodes:",
        "",
        table(report, "validation_on_tuning_actors"),
        "",
        "On the held-out actors:",
        "",
    ]


@dataclasses.dataclass(frozen=True)
class Args:
    """Advisers tuned on one draw of episodes (or one seed set's actors) and quoted on another."""

    runs: str = RUNS
    """A finished sweep folder (one subfolder per env)."""
    validate_runs: Optional[str] = None
    """A sweep of the same spec on other seeds: gains are quoted on its actors (held out), not --runs'."""
    envs: Optional[tuple[str, ...]] = None
    """Envs of the sweep to compare (default: all)."""
    tune_seed: int = 1
    """Seed of the tuning episodes."""
    tune_episodes: int = 5
    """Tuning episodes."""
    validation_seed: int = 2
    """Seed of the validation episodes (not --tune-seed)."""
    validation_episodes: int = 10
    """Validation episodes."""
    horizon: Optional[int] = None
    """Rollout steps (default: the runs' eval horizon)."""
    probe_seed: int = 0
    """Seed of the probing rollouts of the error models."""
    batch: int = 64
    """Advisers rolled out at once."""
    out: str = OUT
    """Folder of advisers.json and ADVISERS.md."""
    readme: str = os.path.join(ROOT, "docs", "tutorials", "adviser.md")
    """The page to put the table in ('' for none)."""
    from_json: Optional[str] = None
    """Only rewrite the markdown from a saved advisers.json."""


def main(argv=None) -> int:
    cpu_backend.configure()
    args = parse_script(Args, argv, __doc__)
    if args.tune_seed == args.validation_seed:
        script_error("--tune-seed and --validation-seed must differ")
    if args.from_json:
        report = read_json(args.from_json)
    else:
        import jax

        envs = read_json(os.path.join(args.runs, "config.json"))["spec"]["envs"]
        chosen = args.envs or envs
        unknown = [e for e in chosen if e not in envs]
        if unknown:
            script_error(f"not in {args.runs}: {', '.join(unknown)} (it has {', '.join(envs)})")
        report = {
            "command": "python experiments/beyond_advisers.py " + " ".join(sys.argv[1:] if argv is None else argv),
            "device": jax.devices()[0].device_kind,
            "envs": [],
        }
        report["device"] = read_json(os.path.join(args.runs, envs[0], "timing.json")).get("device", report["device"])
        report["evaluated_on"] = jax.devices()[0].device_kind
        for env in chosen:
            print(f"{env}:", flush=True)
            held_out = os.path.join(args.validate_runs, env) if args.validate_runs else None
            report["envs"].append(compare_env(os.path.join(args.runs, env), args, held_out))
    os.makedirs(args.out, exist_ok=True)
    text = markdown(report)
    for name, content in (("advisers.json", json.dumps(report, indent=1)), ("ADVISERS.md", text)):
        path = os.path.join(args.out, name)
        write_text(path, content)
        print(f"wrote {path}")
    if args.readme and replace_between(args.readme, README_BEGIN, README_END, table(report)):
        print(f"updated the table in {args.readme}")
    print(table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
