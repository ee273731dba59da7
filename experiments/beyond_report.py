"""``results/beyond/REPORT.md`` and its figures, from saved metrics alone (no rollouts here).

Reads what the other ``experiments/beyond_*.py`` scripts and the GPU runs wrote:

* ``results/beyond/advisers.json`` (``beyond_advisers.py``): advisers tuned on one draw of
  episodes and quoted on another, every actor's identified error model and its Routh-Hurwitz
  verdicts;
* ``results/beyond/robustness.json`` (``beyond_robustness.py``): the same weights under model
  error and disturbances;
* ``results/beyond/sweeps/*/<env>/metrics.json``: the paper sweep rerun, the arm trained for 300
  episodes, the quadcopter trained for 150 (``aac-jax sweep experiments/beyond/*.toml``);
* ``results/paper/<env>/metrics.json``: the committed paper sweep (its per-seed picture);
* ``results/beyond/flights/*/flight_report.json`` (``fly_report.py``), where present.

    python experiments/beyond_report.py              # rewrite REPORT.md and the figures
    python experiments/beyond_report.py --check      # exit 1 if REPORT.md is not what the files give
"""

from __future__ import annotations

import dataclasses
import os
import sys

import numpy as np

from aac_jax.cli import parse_script
from aac_jax.design.stability import PROBE
from aac_jax.files import read_json, save_figure, write_or_check_page
from aac_jax.reports.stats import interval_text
from aac_jax.reports.stats import mean_pm_std as _pm

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BEYOND = os.path.join(ROOT, "results", "beyond")
PAPER = os.path.join(ROOT, "results", "paper")
HALVED = 0.5
MIN_R2 = PROBE.min_r2
"""Below this R^2 in a judged dimension, no verdict (``aac-jax stability``'s default)."""


def judged_dims(env_name: str):
    """The goal dimensions a verdict covers: those the env's steady-state error measures (None: all)."""
    from aac_jax import envs

    dims = envs.make(env_name).steady_state_dims
    return None if dims is None else list(dims)


VEHICLE_LOOP = "vehicle velocity loop (type_mask 3527)"


def _load(path):
    return read_json(path)


def _gains_text(spec) -> str:
    from aac_jax.advising.specs import spec_of

    return spec_of(spec).label


# ---- 1. held-out tuning -------------------------------------------------------------------------
def tuning_section(advisers: dict) -> list[str]:
    lines = [
        "## 1. Gains chosen on one draw of episodes, quoted on another",
        "",
        f"Command: `{advisers['command']}`. Every actor of the paper sweep rerun ({advisers['device']}), "
        "20 per env (5 seeds x SAC / SAC+HER x both training advisers). The candidates ran on a tuning set; the "
        "fixed PID and the adaptive adviser with the lowest mean tuning-set error over all actors were chosen and "
        "are quoted on a disjoint validation set (seeds and goals in `advisers.json`). `aac-jax tune` does the same "
        "for one actor (`--tune-seed`, `--validation-seed`).",
        "",
        "| env | adviser | tuning set: steady-state error | validation set: steady-state error | ITAE | overshoot "
        "| unsettled | on the grid's edge |",
        "|---|---|---|---|---|---|---:|---|",
    ]
    for env in advisers["envs"]:
        candidates = [tuple(c) for c in env["candidates"]]
        tuning = np.asarray(env["tuning_sse"])
        val = {k: np.asarray(v) for k, v in env["validation"].items()}
        for a, name in enumerate(env["quoted"]):
            spec = tuple(env["quoted"][name])
            column = candidates.index(spec) if spec in candidates else None
            tuned = _pm(tuning[:, column]) if column is not None else "—"
            edge = ", ".join(env["tuned_pid_on_grid_edge"]) or "no" if name == "tuned PID" else ""
            lines.append(
                f"| {env['env']} | {name}: {env['labels'][name]} | {tuned} | {_pm(val['steady_state_error'][:, a])} | "
                f"{_pm(val['itae'][:, a], 2)} | {_pm(val['overshoot'][:, a], 3)} | "
                f"{np.mean(val['unsettled'][:, a]):.2f} | {edge} |"
            )
    lines += [
        "",
        "Identified error model per env (`e'' = a0 e + a1 e' + B eps + d`, median over the 20 actors; b: the "
        "diagonal of B):",
        "",
    ]
    lines += ["| env | dim | a0 | a1 | b | R^2 |", "|---|---:|---:|---:|---:|---:|"]
    for env in advisers["envs"]:
        models = env["models"]
        for d in range(len(models[0]["a0"])):
            med = {k: float(np.median([m[k][d] for m in models])) for k in ("a0", "a1", "r2")}
            med["B"] = float(np.median([np.asarray(m["B"])[d, d] for m in models]))
            lines.append(
                f"| {env['env']} | {d} | {med['a0']:.3f} | {med['a1']:.3f} | {med['B']:.3f} | {med['r2']:.2f} |"
            )
    lines += ["", *routh_lines(advisers)]
    return lines


def saved_model(m: dict):
    """An ``ErrorModel`` of one saved actor model (a0, a1, the full B, r2), for the verdicts."""
    from aac_jax.design import stability as st

    B = np.asarray(m["B"], np.float64)
    n = B.shape[0]
    return st.ErrorModel(
        np.asarray(m["a0"]), np.asarray(m["a1"]), B, np.zeros((1, n)), np.asarray(m["r2"]), np.zeros(n), 0, 0
    )


def verdicts_of(env: dict, spec, min_r2: float = MIN_R2, coupled: bool = False) -> list:
    """Routh-Hurwitz per dimension (or, ``coupled``, the closed loop through the full B) on every
    actor's saved error model for the PID ``spec``; None for no adviser or an adviser that is not
    a fixed PID (the adaptive one has no fixed characteristic polynomial)."""
    from aac_jax.advising.specs import Gains, spec_of
    from aac_jax.design import stability as st

    spec = spec_of(spec)
    if not isinstance(spec, Gains) or spec.is_identity:
        return None
    dims = judged_dims(env["env"])
    judge = st.coupled_verdict if coupled else st.model_verdict
    return [str(judge(saved_model(m), spec.kp, spec.ki, spec.kd, min_r2, dims)[0]) for m in env["models"]]


def _observed(unsettled: float) -> str:
    return "settled" if unsettled < 0.5 else "did not settle"


def routh_lines(advisers: dict) -> list[str]:
    """How the Routh-Hurwitz verdicts on the identified models fared against the validation rollouts."""
    lines = [
        "How Routh-Hurwitz fared: each actor's verdict on a quoted fixed PID under its identified model (the "
        "mass-spring-damper judged on its position dimensions 0, 1; no verdict where a judged dimension's fit has "
        f"R^2 < {MIN_R2:g}), against what that PID did on the validation set (settled: at least half the episodes "
        "ended inside the settling band).",
        "",
        "| env | adviser | predicted stable: settled / not | predicted unstable or marginal: settled / not "
        "| no verdict (poor fit) |",
        "|---|---|---|---|---:|",
    ]
    for env in advisers["envs"]:
        unsettled = np.asarray(env["validation"]["unsettled"])
        for a, name in enumerate(env["quoted"]):
            verdicts = verdicts_of(env, env["quoted"][name])
            if verdicts is None:
                continue
            counts = {k: [0, 0] for k in ("stable", "unstable")}
            unknown = 0
            for c, verdict in enumerate(verdicts):
                bad = int(_observed(unsettled[c, a]) != "settled")
                if verdict == "stable":
                    counts["stable"][bad] += 1
                elif verdict in ("unstable", "marginal"):
                    counts["unstable"][bad] += 1
                else:
                    unknown += 1
            lines.append(
                f"| {env['env']} | {name} | {counts['stable'][0]} / {counts['stable'][1]} | "
                f"{counts['unstable'][0]} / {counts['unstable'][1]} | {unknown} |"
            )
    return lines


# ---- 2. robustness ------------------------------------------------------------------------------
def robustness_section(robust: dict) -> tuple[list[str], dict]:
    lines = [
        "## 2. Robustness: the same weights under what training never saw",
        "",
        f"Command: `{robust['command']}` ({robust['device']}). Every actor of the paper sweep rerun (20 per env) on "
        "the env's fixed evaluation episodes; steady-state error (sound), mean ± std over actors, and the success "
        f"rate. Input disturbance: +{robust['disturbance']:g} on every command (action units, 10 % of the range); "
        f"sensor noise: Gaussian, std {robust['noise']:g}, on the state observation; mass: the env's `mass` field "
        "(the robot arm has none). Ratio: the adviser's error over no adviser's in the same cell.",
        "",
    ]
    ratios = []
    for env in robust["envs"]:
        names = list(env["advisers"])
        lines += [
            f"### {env['env']}",
            "",
            "| cell | " + " | ".join(f"{n}: {_gains_text(env['advisers'][n])}" for n in names) + " |",
            "|---|" + "---|" * len(names),
        ]
        for cell in env["cells"]:
            none = np.asarray(cell["none"]["steady_state_error"], np.float64)
            row = [cell["name"]]
            for n in names:
                sse = np.asarray(cell[n]["steady_state_error"], np.float64)
                success = np.mean(cell[n]["success_rate"])
                text = f"{_pm(sse)}, success {success:.2f}"
                if n != "none":
                    ratio = float(np.nanmean(sse) / np.nanmean(none))
                    text += f", ratio {ratio:.2f}"
                    ratios.append((ratio, env["env"], cell["name"], n))
                row.append(text)
            lines.append("| " + " | ".join(row) + " |")
        lines.append("")
    paper = sorted(r for r in ratios if r[3] == "paper PID")
    lines += ["Where the paper's PID helps and where it does not (ratio of mean errors against no adviser):", ""]
    best, worst = paper[0], paper[-1]
    lines.append(f"- helps most: {best[1]}, {best[2]} (ratio {best[0]:.3f});")
    lines.append(f"- helps least: {worst[1]}, {worst[2]} (ratio {worst[0]:.3f});")
    worse = [r for r in ratios if r[0] > 1.0]
    if worse:
        lines.append(
            "- makes the error larger than no adviser (ratio > 1): "
            + "; ".join(f"{r[3]} on {r[1]}, {r[2]} ({r[0]:.2f})" for r in worse)
            + "."
        )
    else:
        lines.append("- no adviser made the mean error larger than no adviser did, in any cell.")
    return lines + [""], {"best": best, "worst": worst}


# ---- 3. per-seed verdicts -----------------------------------------------------------------------
def _per_seed(metrics_path: str, config_path: str):
    """``(cells, sse)`` of a sweep env: sse of shape (cells, chunks, eval advisers)."""
    metrics, config = _load(metrics_path), _load(config_path)
    return config["cells"], np.asarray(metrics["eval"]["steady_state_error"], np.float64), metrics["eval_advisers"]


def per_seed_rows(cells, sse, chunk: int = -1) -> list[dict]:
    """Per (algorithm, training adviser): per-seed error without and with the evaluation adviser."""
    from aac_jax.advising.specs import spec_of

    groups = {}
    for c, cell in enumerate(cells):
        key = ("SAC+HER" if cell["her"] == "future" else "SAC", spec_of(cell["train_adviser"]).label)
        groups.setdefault(key, []).append((cell["seed"], sse[c, chunk, 0], sse[c, chunk, 1]))
    rows = []
    for (algorithm, train), seeds in groups.items():
        none = np.asarray([s[1] for s in seeds])
        advised = np.asarray([s[2] for s in seeds])
        rows.append(
            {
                "algorithm": algorithm,
                "train": train,
                "seeds": [s[0] for s in seeds],
                "none": none,
                "advised": advised,
                "cut": 1.0 - advised / none,
                "halved": int(np.sum(advised <= HALVED * none)),
                "worse": int(np.sum(advised > none)),
            }
        )
    return rows


def seed_detail(row: dict) -> str:
    """``s1: 0.120->0.005 (+95%), ...``: every seed's plain and advised error and the cut."""
    return ", ".join(
        f"s{s}: {a:.3f}->{b:.3f} ({c:+.0%})"
        for s, a, b, c in zip(row["seeds"], row["none"], row["advised"], row["cut"])
    )


def per_seed_section(advisers: dict) -> tuple[list[str], dict]:
    lines = [
        "## 3. Per seed: which trained actors the adviser helps, and whether the stability tools saw it coming",
        "",
        "The evaluation adviser PID(1.3, 0.1, 0.1) against no adviser on the same weights, at the last evaluation "
        "(the sweep's own fixed episodes). 'cut': 1 - advised / plain error per seed; 'halved': seeds whose error "
        "the adviser at least halved; 'worse': seeds it made worse. Mean ± std hides most of this.",
        "",
        "| sweep | env | algorithm, training adviser | per seed: none -> PID (cut) | median none -> PID | halved | "
        "worse |",
        "|---|---|---|---|---|---:|---:|",
    ]
    sources = [
        ("committed paper sweep", PAPER, ("robot_arm", "quadcopter")),
        ("GPU rerun", os.path.join(BEYOND, "sweeps", "paper"), ("robot_arm", "quadcopter")),
    ]
    headline = {}
    for label, folder, envs in sources:
        for env in envs:
            cells, sse, _ = _per_seed(
                os.path.join(folder, env, "metrics.json"), os.path.join(folder, env, "config.json")
            )
            for row in per_seed_rows(cells, sse):
                detail = seed_detail(row)
                lines.append(
                    f"| {label} | {env} | {row['algorithm']}, train {row['train']} | {detail} | "
                    f"{np.median(row['none']):.3f} -> {np.median(row['advised']):.3f} | {row['halved']}/5 | "
                    f"{row['worse']}/5 |"
                )
                if env == "robot_arm" and row["algorithm"] == "SAC" and row["train"].startswith("none"):
                    headline[label] = row
    lines += ["", *confusion_lines(advisers)]
    return lines + [""], headline


def _sha256(path: str) -> str:
    import hashlib

    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def prereg_lines() -> list[str]:
    """The pre-registered stability test: the rule that was scored (the second registration) and the
    first, which it replaced before any judged actor existed; the scored tables where they exist."""
    first = os.path.join(ROOT, "experiments", "stability_rule.toml")
    second = os.path.join(ROOT, "experiments", "stability_rule_v2.toml")
    scored = os.path.join(BEYOND, "stability_prereg", "PREREG.md")
    lines = [
        "### The pre-registered stability test",
        "",
        "Two registrations, both committed before any actor they judge was trained (every actor of the 32-seed "
        "sweeps `experiments/paper32_a` and `paper32_b`): the first, `experiments/stability_rule.toml` (SHA-256 "
        f"`{_sha256(first)}`, commit 4a37e47, 2026-12-16), and the second, `experiments/stability_rule_v2.toml` "
        f"(SHA-256 `{_sha256(second)}`, commit 4655d8d, 2026-12-17), which replaced it for three loopholes an "
        "audit found in the first (it hashed only itself, not the code that scores it; it did not say which of "
        "its informative flags decides; it set no minimum coverage). **The second is the rule scored below**; the "
        "first stays as it was registered and is not scored. Primary verdict: the coupled one at R^2 >= 0.5 on "
        "PID(1.3, 0.1, 0.1); outcome: that adviser's error over the last 5 evaluations above no adviser's. "
        "`experiments/stability_prereg.py` scores it and refuses an edited rule or scorer.",
        "",
    ]
    if os.path.isfile(scored):
        body = open(scored).read().split("\n", 2)[2]  # without its title
        return lines + [
            body.strip(),
            "",
            "### Post hoc, on the 5-seed rerun (the rule was chosen after seeing these)",
            "",
        ]
    return lines + [
        "Not scored yet: the 32-seed sweeps run on a GPU (`bash experiments/device_sweep.sh experiments/paper32_a`, "
        "then `paper32_b`), then `python experiments/stability_prereg.py --sweep results/paper32/paper32_a --sweep "
        "results/paper32/paper32_b`. Until then, what follows is post hoc.",
        "",
        "### Post hoc, on the 5-seed rerun (the rule was chosen after seeing these)",
        "",
    ]


def confusion_lines(advisers: dict) -> list[str]:
    """Routh-Hurwitz on each rerun actor's identified model, for PID(1.3, 0.1, 0.1), against whether that
    adviser made the actor's error worse on the sweep's own evaluation episodes; at the default fit
    threshold, and with every fit trusted (R^2 >= 0) to see what the poorly fitted models would say."""
    lines = [
        "Predicted against observed, per actor of the GPU rerun: `aac-jax stability`'s identification and "
        "Routh-Hurwitz verdict on PID(1.3, 0.1, 0.1), against whether that adviser made the actor's steady-state "
        f"error worse than no adviser (on the sweep's own evaluation episodes); at the default fit threshold "
        f"(R^2 >= {MIN_R2:g}), and with every fit trusted (R^2 >= 0). 'Per dimension' is the paper's Routh-Hurwitz "
        "on each dimension's b = B_ii; 'coupled' (new in `aac-jax stability`, `stability.coupled_verdict`) judges the "
        "closed loop of all judged dimensions through the full fitted B, whose off-diagonal terms couple them.",
        "",
        "| env | verdict | fit threshold | predicted stable: helped / made worse | predicted unstable or marginal: "
        "helped / made worse | no verdict: helped / made worse |",
        "|---|---|---|---|---|---|",
    ]
    lines = prereg_lines() + lines
    runs = os.path.join(BEYOND, "sweeps", "paper")
    for env in advisers["envs"]:
        cells, sse, _ = _per_seed(
            os.path.join(runs, env["env"], "metrics.json"), os.path.join(runs, env["env"], "config.json")
        )
        worse = sse[:, -1, 1] > sse[:, -1, 0]
        for coupled in (False, True):
            for min_r2 in (MIN_R2, 0.0):
                table = {"stable": [0, 0], "unstable": [0, 0], "no verdict": [0, 0]}
                for c, verdict in enumerate(verdicts_of(env, env["quoted"]["paper PID"], min_r2, coupled)):
                    key = (
                        "stable"
                        if verdict == "stable"
                        else "unstable"
                        if verdict in ("unstable", "marginal")
                        else "no verdict"
                    )
                    table[key][int(worse[c])] += 1
                lines.append(
                    f"| {env['env']} | {'coupled, full B' if coupled else 'per dimension'} | R^2 >= {min_r2:g} | "
                    + " | ".join(f"{table[k][0]} / {table[k][1]}" for k in ("stable", "unstable", "no verdict"))
                    + " |"
                )
    return lines


def budget_section() -> list[str]:
    path = os.path.join(BEYOND, "sweeps", "arm_budget", "robot_arm")
    if not os.path.isfile(os.path.join(path, "metrics.json")):
        return []
    cells, sse, _ = _per_seed(os.path.join(path, "metrics.json"), os.path.join(path, "config.json"))
    timing = _load(os.path.join(path, "timing.json"))
    lines = [
        "### The arm under plain SAC, by training budget",
        "",
        f"`aac-jax sweep experiments/beyond/arm_budget` ({timing['device']}): 5 seeds, no HER, no training adviser, "
        "300 episodes, one run evaluated after 51, 150 and 300 episodes (nothing in training depends on the total, "
        "so its first N episodes are an N-episode run of this 5-cell program). Its 51-episode figures differ from "
        "the GPU rerun's plain-SAC seeds, which were trained in a 20-cell program: the same seeds in a batch of "
        "another width round differently on the GPU, and training amplifies that.",
        "",
        "| episodes | per seed: none -> PID (cut) | median none -> PID | halved | worse |",
        "|---:|---|---|---:|---:|",
    ]
    for episodes in (51, 150, 300):
        row = per_seed_rows(cells, sse, chunk=episodes - 1)[0]
        lines.append(
            f"| {episodes} | {seed_detail(row)} | {np.median(row['none']):.3f} -> {np.median(row['advised']):.3f} | "
            f"{row['halved']}/5 | {row['worse']}/5 |"
        )
    return lines + [""]


# ---- 4. the quadcopter against the vehicle's own loop ------------------------------------------
def like_for_like_lines(report) -> list[str]:
    """The flights with both vehicle loops, many goals and repeats, intervals (fly_report.py's summary)."""
    if report is None or "summary" not in report:
        return []
    summary = report["summary"]
    aac = next((n for n in summary if n.startswith("policy + adviser")), None)
    lines = [
        "### Like for like: both loops, 10 goals x 3 repeats, intervals",
        "",
        f"`results/beyond/flights/like_for_like/` (`{report['command']}`): the committed actor "
        "(`results/beyond/sweeps/quad_longer/quadcopter`, cell 3, whose weights `make fly-report` flies again; chosen "
        "before these flights as the seed of its sweep with the lowest error under PID(1.3, 0.1, 0.1) on the sweep's "
        "own evaluation episodes: a selection that favours AAC), "
        f"{len(report['goals_ned'])} seeded goals x {report['repeats']} flights per controller, every flight and the "
        "pure sim starting in a hover. Besides PX4's velocity loop as the vehicle runs it (every 5 ms on the true "
        f"velocity), the same loop runs at the policy's {report['policy_rate_hz']:g} Hz on the velocity the vehicle "
        "sends in LOCAL_POSITION_NED, its output held between updates as the policy's setpoints are: the baseline "
        "like for like. Intervals: 95 % bootstrap over goals; ratios paired by goal.",
        "",
        "| controller | over MAVLink, mean [95 % CI] (m/s) | spread between repeats (m/s) | pure sim [95 % CI] (m/s) | x PX4's loop [95 % CI] | x the loop at the policy's rate [95 % CI] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    ci = lambda i, d=4: interval_text(i, f".{d}f")  # noqa: E731
    for name, m in summary.items():
        spread = "" if m["repeat_std"] is None else f"{m['repeat_std']:.4f}"
        cells = [
            ci(m["interval"]),
            spread,
            ci(m["pure_sim_interval"]) if "pure_sim_interval" in m else "",
            ci(m["x_vehicle_loop"], 2) if "x_vehicle_loop" in m else "",
            ci(m["x_matched_loop"], 2) if "x_matched_loop" in m else "",
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    if aac and "x_matched_loop" in summary[aac]:
        r = summary[aac]["x_matched_loop"]
        verdict = "lower than" if r["high"] < 1 else ("higher than" if r["low"] > 1 else "not told apart from")
        lines += [
            "",
            f"Like for like, AAC ({aac}) leaves an error {verdict} the vehicle's loop at the policy's rate: "
            f"{r['point']:.2f}x [{r['low']:.2f}, {r['high']:.2f}]; against PX4's loop at its own rate, "
            f"{summary[aac]['x_vehicle_loop']['point']:.2f}x.",
        ]
    return lines + [""]


def like_for_like_headline() -> str:
    path = os.path.join(BEYOND, "flights", "like_for_like", "flight_report.json")
    if not os.path.isfile(path):
        return ""
    report = _load(path)
    summary = report["summary"]
    aac = next((n for n in summary if n.startswith("policy + adviser")), None)
    if aac is None or "x_matched_loop" not in summary[aac]:
        return ""
    a, r = summary[aac], summary[aac]["x_matched_loop"]
    matched = next(n for n in summary if "policy's rate" in n)
    return (
        f"- Quadcopter over MAVLink, like for like ({len(report['goals_ned'])} goals x {report['repeats']} flights): "
        f"{aac} {a['interval']['point']:.4f} m/s [{a['interval']['low']:.4f}, {a['interval']['high']:.4f}] against "
        f"{summary[matched]['interval']['point']:.4f} m/s for the vehicle's loop at the policy's rate on telemetry "
        f"(x{interval_text(r, '.2f')}) and x{a['x_vehicle_loop']['point']:.2f} PX4's loop at its own rate."
    )


def flights_section() -> tuple[list[str], dict]:
    folder = os.path.join(BEYOND, "flights")
    reports = []
    committed = os.path.join(ROOT, "results", "deploy", "flight_report.json")
    if os.path.isfile(committed):  # the starting point: the paper sweep's policy, results/deploy/FLIGHTS.md
        reports.append(("results/deploy (paper sweep, cell 17)", _load(committed)))
    if os.path.isdir(folder):
        for name in sorted(os.listdir(folder)):
            path = os.path.join(folder, name, "flight_report.json")
            if os.path.isfile(path):
                reports.append((name, _load(path)))
    lines = ["## 4. The quadcopter against the vehicle's own velocity loop, over MAVLink", ""]
    if not reports:
        return lines + ["No flight reports under `results/beyond/flights/` yet.", ""], {}
    lines += like_for_like_lines(dict(reports).get("like_for_like"))
    reports = [(name, r) for name, r in reports if name != "like_for_like"]
    lines += [
        "### The earlier flights: 3 goals, one flight each, the pure sim from rest",
        "",
        "Each flight: real `aac-jax fly` and `aac-jax sim-vehicle` processes, MAVLink 2 signed over UDP, real time, "
        "the three goals of `experiments/fly_report.py`; steady-state error = mean |v - g| over the last 10 s. "
        "The pure sim flies the same policy and adviser without the bridge. `quad_longer_cell3`: seed 4 of "
        "`experiments/beyond/quad_longer` (SAC+HER, training adviser PID(1.3, 0.01, 0.01), 150 episodes instead of "
        "51), the seed with the lowest error under PID(1.3, 0.1, 0.1) on the sweep's own evaluation episodes (not "
        "on these goals); PID(0.5, 0.05, 0.1) is the quadcopter's validated gains of section 1. `_mass1.3`: the "
        "same flights with the simulated vehicle 30 % heavier (`sim-vehicle --env-set mass=0.65`), for both "
        "controllers. `_actor_gains`: gains chosen for this one actor, `aac-jax tune --run "
        "results/beyond/sweeps/quad_longer/quadcopter --cell 3 --kp 0.5:1.25:0.25 --ki 0.2:1.2:0.2 --kd 0:0.2:0.1` "
        f"({actor_tune_line()}; `results/beyond/tune_quad_longer_cell3.json`).",
        "",
        "| flights | controller | over MAVLink, mean of 3 goals (m/s) | pure sim (m/s) | x the vehicle loop |",
        "|---|---|---:|---:|---:|",
    ]
    best = {}
    for name, report in reports:
        mean = report["mean_over_goals"]
        loop = mean.get(VEHICLE_LOOP, {}).get("mavlink_steady_state_error")
        for controller, m in mean.items():
            sse = m["mavlink_steady_state_error"]
            # the pure sim flies the policy's own env: no comparison for a vehicle changed under it
            sim = None if report.get("vehicle_env_set") else m.get("pure_sim_steady_state_error")
            ratio = f"{sse / loop:.2f}" if loop else ""
            lines.append(f"| {name} | {controller} | {sse:.4f} | {'' if sim is None else f'{sim:.4f}'} | {ratio} |")
            if controller != VEHICLE_LOOP and "no adviser" not in controller and not report.get("vehicle_env_set"):
                if not best or sse < best["sse"]:
                    best = {"sse": sse, "flights": name, "controller": controller, "loop": loop}
    lines += ["", "Commands: " + "; ".join(f"`{r['command']}`" for _, r in reports), ""]
    if best:
        report = dict(reports)[best["flights"]]
        sim = report["mean_over_goals"][best["controller"]].get("pure_sim_steady_state_error")
        lines += [
            f"Where the error comes from, for the best AAC flights ({best['controller']}, {best['flights']}): "
            f"{best['sse']:.4f} m/s over MAVLink, {sim:.4f} m/s in the pure simulator for the same policy and adviser, "
            f"so the bridge (timing, the thrust mapping, telemetry) adds {best['sse'] - sim:+.4f} m/s and the policy "
            f"with its adviser leaves {sim:.4f} m/s on its own, against the vehicle loop's {best['loop']:.4f} m/s. "
            f"The goal (at most 0.095 m/s, 1.5x the loop) is {'met' if best['sse'] <= 0.095 else 'not met'}: "
            f"{best['sse'] / best['loop']:.2f}x the loop.",
            "",
        ]
    return lines, best


def actor_tune_line() -> str:
    """The chosen gains of the quadcopter actor's own tune run, on its tuning and validation sets."""
    tuned = _load(os.path.join(BEYOND, "tune_quad_longer_cell3.json"))
    b = tuned["best"]
    sse, val = tuned["metrics"]["steady_state_error"], tuned["validation_metrics"]["steady_state_error"]
    return (
        f"chosen PID({tuned['kp'][b]:g}, {tuned['ki'][b]:g}, {tuned['kd'][b]:g}) on {tuned['tuning_set']['episodes']} "
        f"tuning episodes (seed {tuned['tuning_set']['seed']}): {sse[b]:.4f}; on {tuned['validation_set']['episodes']} "
        f"validation episodes (seed {tuned['validation_set']['seed']}): {val[b]:.4f}, against {val[-1]:.4f} for the "
        "paper's gains"
    )


def perturbed_flights() -> list[tuple]:
    """``(flights, AAC controller, its error, the vehicle loop's)`` of every flight report with a changed vehicle."""
    folder = os.path.join(BEYOND, "flights")
    rows = []
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        path = os.path.join(folder, name, "flight_report.json")
        if not os.path.isfile(path) or not _load(path).get("vehicle_env_set"):
            continue
        report = _load(path)
        mean = report["mean_over_goals"]
        loop = mean[VEHICLE_LOOP]["mavlink_steady_state_error"]
        for controller, m in mean.items():
            if controller != VEHICLE_LOOP:
                label = f"{name} (vehicle {', '.join(report['vehicle_env_set'])})"
                rows.append((label, controller, m["mavlink_steady_state_error"], loop))
    return rows


def figures(robust: dict, out: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    fig, axes = plt.subplots(1, len(robust["envs"]), figsize=(5 * len(robust["envs"]), 4), squeeze=False)
    for ax, env in zip(axes[0], robust["envs"]):
        names = list(env["advisers"])
        x = np.arange(len(env["cells"]))
        width = 0.8 / len(names)
        for i, n in enumerate(names):
            means = [np.nanmean(c[n]["steady_state_error"]) for c in env["cells"]]
            ax.bar(x + i * width, means, width, label=n)
        ax.set_xticks(x + 0.4 - width / 2, [c["name"] for c in env["cells"]], rotation=35, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_title(env["env"], fontsize=10)
        ax.set_ylabel("steady-state error (mean over actors)")
    axes[0][0].legend(fontsize=7)
    written.append(save_figure(fig, os.path.join(out, "robustness.png")))

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, env in zip(axes, ("robot_arm", "quadcopter")):
        for label, folder, marker in (
            ("committed sweep", PAPER, "o"),
            ("GPU rerun", os.path.join(BEYOND, "sweeps", "paper"), "^"),
        ):
            cells, sse, _ = _per_seed(
                os.path.join(folder, env, "metrics.json"), os.path.join(folder, env, "config.json")
            )
            ax.scatter(sse[:, -1, 0], sse[:, -1, 1], marker=marker, label=label, alpha=0.7)
        lim = [1e-3, 3]
        ax.plot(lim, lim, "k--", lw=0.8, label="no change")
        ax.plot(lim, [HALVED * v for v in lim], "k:", lw=0.8, label="halved")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("no adviser: steady-state error")
        ax.set_ylabel("PID(1.3, 0.1, 0.1): steady-state error")
        ax.set_title(f"{env}: every actor (seed x strategy)", fontsize=10)
        ax.legend(fontsize=7)
    written.append(save_figure(fig, os.path.join(out, "per_seed.png")))
    return written


def report_text(with_figures: bool = True) -> str:
    advisers = _load(os.path.join(BEYOND, "advisers.json"))
    robust = _load(os.path.join(BEYOND, "robustness.json"))
    if with_figures:
        figures(robust, BEYOND)
    robust_lines, robust_head = robustness_section(robust)
    seed_lines, seed_head = per_seed_section(advisers)
    flight_lines, flight_best = flights_section()
    flight_perturbed = perturbed_flights()
    head = [
        "# Beyond the paper, measured",
        "",
        "Generated by `python experiments/beyond_report.py` from the saved metrics in `results/beyond/` and "
        "`results/paper/` (the test `tests/test_beyond_report.py` regenerates it). Figures: `robustness.png`, "
        "`per_seed.png`. GPU figures name their card; the weights came from `aac-jax sweep experiments/paper` "
        "rerun on the GPU (`results/beyond/sweeps/paper`, actors in `actors.msgpack`).",
        "",
        "## Headlines",
        "",
    ]
    for env in advisers["envs"]:
        sse = np.asarray(env["validation"]["steady_state_error"])
        names = list(env["quoted"])
        paper, tuned = names.index("paper PID"), names.index("tuned PID")
        head.append(
            f"- {env['env']}: validated {env['labels']['tuned PID']} {np.nanmean(sse[:, tuned]):.4f} against the "
            f"paper's {np.nanmean(sse[:, paper]):.4f} (validation set, mean over 20 actors); adaptive "
            f"{env['labels']['tuned adaptive']} {np.nanmean(sse[:, names.index('tuned adaptive')]):.4f}."
        )
    best, worst = robust_head["best"], robust_head["worst"]
    head.append(
        f"- Robustness, paper PID vs none: helps most on {best[1]}, {best[2]} (error x{best[0]:.3f}); least on "
        f"{worst[1]}, {worst[2]} (x{worst[0]:.3f})."
    )
    if flight_best:
        loop = flight_best["loop"]
        head.append(
            f"- Quadcopter over MAVLink: best AAC flight {flight_best['sse']:.4f} m/s ({flight_best['controller']}, "
            f"{flight_best['flights']}) against the vehicle loop's {loop:.4f} m/s in the same flights "
            f"(x{flight_best['sse'] / loop:.2f}; the goal was at most 0.095 m/s and 1.5x)."
        )
    like = like_for_like_headline()
    if like:
        head.append(like)
    for name, controller, sse, loop in flight_perturbed:
        head.append(
            f"- Quadcopter over MAVLink, {name}: {controller} {sse:.4f} m/s against the vehicle loop's {loop:.4f} m/s."
        )
    for label, row in seed_head.items():
        head.append(
            f"- Arm, plain SAC, {label}: the adviser halved the error on {row['halved']}/5 seeds and made it worse on "
            f"{row['worse']}/5 (cuts " + ", ".join(f"s{s} {c:+.0%}" for s, c in zip(row["seeds"], row["cut"])) + ")."
        )
    lines = head + [""] + tuning_section(advisers) + [""] + robust_lines + seed_lines + budget_section()
    lines += flight_lines
    return "\n".join(lines).rstrip() + "\n"


@dataclasses.dataclass(frozen=True)
class Args:
    """Write results/beyond/REPORT.md from the committed files."""

    check: bool = False
    """Exit 1 when REPORT.md differs from what the files give."""
    out: str = os.path.join(BEYOND, "REPORT.md")
    """Where REPORT.md goes."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    text = report_text(with_figures=not args.check)
    return write_or_check_page(args.out, text, args.check, "the saved metrics")


if __name__ == "__main__":
    sys.exit(main())
