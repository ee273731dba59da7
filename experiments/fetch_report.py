"""The Fetch results page: the MJX envs against Gymnasium-Robotics, their speed, and the authors'
question (does an adviser help a Fetch actor trained here?) as far as the committed sweeps answer it.

    python experiments/fetch_report.py            # writes results/fetch/FETCH.md
    python experiments/fetch_report.py --check    # only says whether it is current

Reads only committed files: ``results/fetch/validation.json`` (experiments/fetch_validation.py),
the Fetch rows of ``results/bench_envs.json`` (experiments/bench_envs.py) and every finished sweep
folder under ``results/fetch/`` (``config.json`` and ``results.json``, as ``aac-jax sweep`` wrote
them). The docs site shows the page as "Fetch, trained here".
"""

from __future__ import annotations

import dataclasses
import glob
import os
import sys

from aac_jax.cli import parse_script
from aac_jax.files import read_json, write_or_check_page
from aac_jax.reports import stats
from aac_jax.reports.stats import interval_text

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LEARNT = 0.5
"""No adviser's success at the last evaluation below this: the actors have not learnt the task."""
GPU_SPECS = (
    "experiments/fetch_push_gpu_normalised.toml",
    "experiments/fetch_push_gpu_update_heavy.toml",
    "experiments/fetch_pick_and_place_gpu.toml",
    "experiments/fetch_pick_and_place_gpu_update_heavy.toml",
    "experiments/fetch_pick_and_place_gpu_8_seeds.toml",
)
"""The GPU sweeps the page waits for; one is listed as not run until its folder is committed."""
GOAL_SUCCESS = 0.9
GOAL_SEEDS = 8
"""Push and pick-and-place count as learnt at this success without an adviser, over this many seeds."""
BUILT_AHEAD = 1.5
"""A first chunk under this many median chunks holds no warp kernel build (the kernels were built earlier)."""
FRESH_MACHINE = ("push_gpu_update_heavy",)
"""Sweep folders that ran first on a freshly started device machine (the device tool's reply said it
was not warm): no XLA compile cache and no warp kernel cache, so their compile and first chunk are cold."""
GPU = os.path.join(ROOT, "results", "fetch", "gpu")
"""The Fetch measurements made on a GPU (experiments/device_fetch.sh), one file per stage."""
STEP_GOAL = 200_000
"""Env steps/s the whole FetchPush step should reach at 4,096 envs."""
GOAL_ENVS = 4096
OVERHEAD_GOAL = 1.3
"""The whole env step's time over the bare physics loop of its backend, at most."""
GAP_GOAL_M = 0.002
"""Reach's gripper within this of Gymnasium-Robotics' over a random episode."""


def _bench_rows(bench: dict) -> dict:
    """``{(env, physics, parallel envs): {kind: row}}`` of an env benchmark's Fetch rows."""
    rows = {}
    for r in bench["runs"]:
        if r["env"].startswith("fetch_"):
            rows.setdefault((r["env"], r.get("physics", "mjx"), r["parallel_envs"]), {})[r.get("kind", "env")] = r
    return rows


def overhead(pair: dict):
    """The whole env step's time over the bare physics loop's (None without both)."""
    if "env" not in pair or "bare" not in pair:
        return None
    return pair["bare"]["env_steps_per_s"] / pair["env"]["env_steps_per_s"]


def extra_ms(pair: dict, n: int) -> float:
    """Milliseconds one step of all ``n`` envs spends beyond its physics alone."""
    return 1e3 * n * (1.0 / pair["env"]["env_steps_per_s"] - 1.0 / pair["bare"]["env_steps_per_s"])


def backends_table(bench: dict) -> list[str]:
    """Per env, backend and parallel envs: the whole env step beside its physics alone."""
    lines = [
        "| env | backend | parallel envs | whole env step (env steps/s) | physics alone (env steps/s) "
        "| env step time / physics time | time beyond the physics per step of all envs (ms) "
        "| compile of the whole step (s) |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for (env, physics, n), pair in sorted(_bench_rows(bench).items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
        rate = lambda kind: f"{pair[kind]['env_steps_per_s']:,.0f}" if kind in pair else "not run"  # noqa: E731
        ratio = overhead(pair)
        compile_s = f"{pair['env']['compile_s']:.1f}" if "env" in pair else "not run"
        extra = "not run" if ratio is None else f"{extra_ms(pair, n):.1f}"
        lines.append(
            f"| {env} | {physics} | {n:,} | {rate('env')} | {rate('bare')} | "
            f"{'not run' if ratio is None else f'{ratio:.2f}x'} | {extra} | {compile_s} |"
        )
    return lines


def backend_goals(bench: dict) -> list[str]:
    """The step-rate and overhead goals at 4,096 envs, each met or missed, from the rows."""
    rows = _bench_rows(bench)
    push = {p: rows.get(("fetch_push", p, GOAL_ENVS), {}) for p in ("mjx-warp", "mjx")}
    lines = []
    if "env" in push["mjx-warp"]:
        rate = push["mjx-warp"]["env"]["env_steps_per_s"]
        verdict = "met" if rate >= STEP_GOAL else f"missed, {rate / STEP_GOAL:.0%} of it"
        line = (
            f"- FetchPush's whole env step at {GOAL_ENVS:,} envs on MuJoCo Warp: {rate:,.0f} env steps/s, against "
            f"the goal of {STEP_GOAL:,} ({verdict})"
        )
        if "env" in push["mjx"]:
            line += f"; {rate / push['mjx']['env']['env_steps_per_s']:.1f}x MJX's JAX backend on the same card"
        lines.append(line + ".")
    for physics, pair in push.items():
        ratio = overhead(pair)
        if ratio is not None:
            verdict = "met" if ratio <= OVERHEAD_GOAL else "missed"
            lines.append(
                f"- FetchPush on {physics} at {GOAL_ENVS:,} envs: the whole env step takes {ratio:.2f}x the time of "
                f"its physics alone (goal at most {OVERHEAD_GOAL}x: {verdict})."
            )
    return lines


CONTACT_KERNELS = ("ccd_kernel", "efc_contact", "update_constraint", "update_gradient", "narrowphase")
"""MuJoCo Warp's kernels whose work grows with the contacts (collision, the contact Jacobian, the
constraint solver's initialisation and gradient), by part of their names."""


def contact_account(kinds: dict):
    """``(wall, device busy, contact kernels)`` in ms per env step: how much more the physics hook
    (random actions) takes than its control steps alone (constant controls), from the two traces;
    None without both traces."""
    hook, alone = kinds.get("hook", {}).get("trace"), kinds.get("substeps", {}).get("trace")
    if not hook or not alone:
        return None
    steps = kinds["hook"]["steps"]
    contact = lambda trace: sum(  # noqa: E731
        k["total_s"] for k in trace["top"] if any(part in k["name"] for part in CONTACT_KERNELS)
    )
    per_step = lambda seconds: 1e3 * seconds / steps  # noqa: E731
    return (
        per_step(hook["wall_s"] - alone["wall_s"]),
        per_step(hook["device_busy_s"] - alone["device_busy_s"]),
        per_step(contact(hook) - contact(alone)),
    )


def profile_account(profile: dict, bench: dict, path: str) -> list[str]:
    """Where a warp step of all 4,096 envs goes, env by env: the physics alone (the benchmark's
    bare loop, same lease), the physics hook beyond it, the env step beyond the hook, and the
    auto-reset beyond the step; then the trace's kernels and the device's busy share."""
    bare = _bench_rows(bench)
    parts, variants = {}, []
    for r in profile["runs"]:
        if r["physics"] == "mjx-warp" and r["parallel_envs"] == GOAL_ENVS and r.get("graph_mode") in (None, "warp"):
            if set(r.get("overrides", {})) <= {"physics"}:
                parts.setdefault(r["env"], {})[r["kind"]] = r
            elif r["kind"] == "env":
                variants.append(r)
    ms = lambda row: 1e3 * GOAL_ENVS / row["env_steps_per_s"]  # noqa: E731
    busy = lambda row: f"{row['trace']['busy_fraction']:.0%}" if "trace" in row else "not traced"  # noqa: E731
    lines = [
        "| env | physics alone (ms) | its control steps from the carried state (ms) | physics hook (ms) "
        "| env step (ms) | whole step with auto-reset (ms) | a reset of all envs (ms) | kernels per env step "
        "| device busy: physics alone / whole step |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for env, kinds in sorted(parts.items()):
        # the physics alone of the same call where the profile timed it, else the benchmark's (same lease)
        physics = kinds.get("bare") or bare.get((env, "mjx-warp", GOAL_ENVS), {}).get("bare")
        if physics is None or not all(k in kinds for k in ("env", "hook", "step", "reset")):
            continue
        substeps = f"{ms(kinds['substeps']):.1f}" if "substeps" in kinds else "not run"
        trace = kinds["env"].get("trace", {})
        lines.append(
            f"| {env} | {ms(physics):.1f} | {substeps} | {ms(kinds['hook']):.1f} | {ms(kinds['step']):.1f} "
            f"| {ms(kinds['env']):.1f} | {ms(kinds['reset']):.2f} | {trace.get('kernels_per_env_step', float('nan')):,.0f} "
            f"| {busy(physics)} / {busy(kinds['env'])} |"
        )
    if len(lines) == 2:
        return []
    complete = {
        e: k for e, k in parts.items() if all(x in k for x in ("env", "hook")) and (e, "mjx-warp", GOAL_ENVS) in bare
    }
    beyond_hook = max(1.0 - ms(k["hook"]) / ms(k["env"]) for k in complete.values())
    hook_extra = [
        ms(k["hook"]) - ms(k.get("bare") or bare[(e, "mjx-warp", GOAL_ENVS)]["bare"]) for e, k in complete.items()
    ]
    push = parts.get("fetch_push", {}).get("env", {}).get("trace")
    top = (
        "; ".join(f"{k['name'].split('__locals__')[0].lstrip('_')} {k['share']:.0%}" for k in push["top"][:5])
        if push
        else "not traced"
    )
    return [
        f"Per step of all {GOAL_ENVS:,} envs on MuJoCo Warp, each part timed alone (`experiments/bench_envs.py "
        f"--profile`, `{os.path.relpath(os.path.join(GPU, path), ROOT)}`, {profile['device']}; the "
        "physics alone from the benchmark above, same lease). The physics hook is the action's mocap and finger "
        "targets, the 20 physics steps, the blocked gripper's positions and the carried state with its "
        "observation; the env step adds the reward, success and the adviser; the whole step adds the auto-reset.",
        "",
        *lines,
        "",
        f"Beyond the physics hook, the reward, success, adviser and auto-reset take at most {beyond_hook:.0%} of the "
        f"whole step. The hook takes {min(hook_extra):.1f} to {max(hook_extra):.1f} ms more than the physics alone. "
        "Its physics runs under the env's random actions and the physics alone under constant controls from the "
        "start, so the two do not do the same physics work. The kernels that take the most device time in the whole push step "
        f"(share of device time): {top}.",
        *contact_lines(parts),
        *[
            f"- {v['env']} with {', '.join(f'{k}={x}' for k, x in v['overrides'].items() if k != 'physics')}: the "
            f"whole step takes {ms(v):.1f} ms, against {ms(parts[v['env']]['env']):.1f} ms with the defaults."
            for v in variants
            if "env" in parts.get(v["env"], {})
        ],
    ]


def contact_lines(parts: dict) -> list[str]:
    """What the hook's extra time over its control steps alone is made of, env by env, from the traces."""
    lines = []
    for env, kinds in sorted(parts.items()):
        account = contact_account(kinds)
        if account is None or "env" not in kinds or "bare" not in kinds:
            continue
        wall, busy, contact = account
        ms = lambda row: 1e3 * GOAL_ENVS / row["env_steps_per_s"]  # noqa: E731
        lines.append(
            f"- {env}: in the traces, the hook takes {wall:.1f} ms per step more than its control steps alone: "
            f"{busy:.1f} ms more device work, {wall - busy:.1f} ms more with the device idle between launches. "
            f"The contact kernels ({', '.join(CONTACT_KERNELS)}) take {contact:.1f} ms more: the physics work "
            "that the moving arm adds, not the wrapper's. "
            f"The whole step less that contact work takes {(ms(kinds['env']) - contact) / ms(kinds['bare']):.2f}x "
            "the physics alone (an estimate from the traces, not a timed loop)."
        )
    if lines:
        lines[:0] = ["", ""]
        lines.insert(
            1,
            "The hook against its control steps alone (the same 20 physics steps from the same carried state, "
            "under constant controls), traced, per step of all envs:",
        )
    return lines


def dynamics_table(results: list) -> list[str]:
    """The reach residual of each backend: to Gymnasium-Robotics, and to MuJoCo's C engine on the
    same model, against the 2 mm goal."""
    lines = [
        "| backend | device | reach episodes x steps | largest gripper gap to Gymnasium-Robotics (mm) "
        "| largest gap to MuJoCo C on this model (mm) | within 2 mm of Gymnasium-Robotics |",
        "|---|---|---|---:|---:|---|",
    ]
    for path, d in results:
        gap = d["gaps_m"]["mjx_vs_gymnasium"]["max"]
        lines.append(
            f"| {d.get('physics', 'mjx')} | {d.get('device', 'cpu')} | {d['episodes']} x {d['steps']} | "
            f"{gap * 1e3:.2f} | {d['gaps_m']['mjx_vs_c_ours']['max'] * 1e3:.3f} | "
            f"{'yes' if gap <= GAP_GOAL_M else 'no'} (`{os.path.relpath(path, ROOT)}`) |"
        )
    return lines


GPU_FILES = {
    "bench": "bench_envs_h200.json",
    "profile": "profile_warp_h200.json",
    "validation": ("validation_jax_h200.json", "validation_warp_h200.json"),
    "dynamics": ("dynamics_jax_h200.json", "dynamics_warp_h200.json"),
}
"""The committed GPU files under results/fetch/gpu/ the page renders first: one lease of one card."""
LATER_LEASES = ({"bench": "bench_envs_h100.json", "profile": "profile_warp_h100.json"},)
"""Later leases' benchmark and profile files (other cards, so other tables)."""


def lease_section(files: dict) -> list[str]:
    """A later lease's tables: its card's two backends and the profile of its warp step."""
    bench_path = os.path.join(GPU, files["bench"])
    bench = read_json(bench_path, "Fetch GPU benchmark")
    profile = read_json(os.path.join(GPU, files["profile"]), "Fetch GPU profile")
    return [
        f"### Another lease: {bench['device']}",
        "",
        f"The same stages on another card (`{os.path.relpath(bench_path, ROOT)}`: "
        + "; ".join(f"`{c}`" for c in bench["commands"])
        + f"; the profile: `{profile['command']}`), {bench['lease']}.",
        "",
        *backends_table(bench),
        "",
        *backend_goals(bench),
        "",
        *profile_account(profile, bench, files["profile"]),
        "",
    ]


def gpu_section() -> list[str]:
    """MJX's two backends on a GPU: speed, where the warp step's time goes, and faithfulness."""
    bench_path = os.path.join(GPU, GPU_FILES["bench"])
    if not os.path.exists(bench_path):
        return []
    bench = read_json(bench_path, "Fetch GPU benchmark")
    profile = read_json(os.path.join(GPU, GPU_FILES["profile"]), "Fetch GPU profile")
    validations = [(p, read_json(os.path.join(GPU, p), "Fetch validation")) for p in GPU_FILES["validation"]]
    dynamics = [
        (
            os.path.join(ROOT, "results", "fetch", "dynamics.json"),
            read_json(os.path.join(ROOT, "results", "fetch", "dynamics.json"), "Fetch dynamics"),
        )
    ]
    dynamics += [
        (os.path.join(GPU, p), read_json(os.path.join(GPU, p), "Fetch dynamics")) for p in GPU_FILES["dynamics"]
    ]
    lines = [
        "## MJX's two backends on a GPU",
        "",
        f"`--env-set physics=mjx-warp` steps the Fetch envs on MuJoCo Warp (`envs/mjx_backend.py`); `physics=mjx`, "
        f"the default, on MJX's JAX implementation. Measured on one {bench['device']} in one lease "
        f"(`{os.path.relpath(bench_path, ROOT)}`: " + "; ".join(f"`{c}`" for c in bench["commands"]) + "). "
        "Whole env step: random actions, the env step with a PID adviser, reward and success, and the auto-reset, "
        "in a jitted scan (`experiments/bench_envs.py`; 50 steps on warp, 20 on the JAX backend); physics alone: "
        "the env's model stepped `n_substeps` times per env step under constant controls, from the env's own "
        "starts. The JAX backend's programs were compiled 12 at a time (its compile times are each one's own wall "
        "time beside the others), warp's 8 at a time.",
        "",
        *backends_table(bench),
        "",
        *backend_goals(bench),
        "",
        *profile_account(profile, bench, GPU_FILES["profile"]),
        "",
        "The reach residual taken apart (`experiments/fetch_dynamics.py`, 3 random reach episodes from "
        "Gymnasium-Robotics' resets): MuJoCo Warp follows MuJoCo's C engine on this project's model, and so "
        "Gymnasium-Robotics, where the JAX backend departs from both by the weld's reference acceleration, on the "
        "GPU as on the CPU.",
        "",
        *dynamics_table(dynamics),
        "",
    ]
    for path, validation in validations:
        lines += [
            f"Paired episodes on {validation['physics']} (`{os.path.relpath(os.path.join(GPU, path), ROOT)}`, "
            f"`python experiments/fetch_validation.py --physics {validation['physics']}`, on the "
            f"{validation['device']}; each episode's outcome is in the file):",
            "",
            *validation_table(validation),
            "",
            *statistics_table(validation),
            "",
        ]
    for files in LATER_LEASES:
        lines += lease_section(files)
    return lines


def statistics_table(validation: dict) -> list[str]:
    """The 100-episode paired statistics, and the scripted pushes under the env's other solver settings."""
    lines = [
        "| env | policy | env settings | episodes | success ours / theirs | success difference (95 %) "
        "| return ours / theirs | return difference (95 %) |",
        "|---|---|---|---:|---|---|---|---|",
    ]
    rows = [(r, "the defaults") for r in validation.get("batched", [])] + [
        (r, ", ".join(f"{k}={v}" for k, v in r["overrides"].items())) for r in validation.get("solver_checks", [])
    ]
    for r, settings in rows:
        ok, ret = r["success_difference"], r["return_difference"]
        lines.append(
            f"| {r['env']} | {r['policy']} | {settings} | {r['episodes']} | {r['success_ours']['point']:.0%} / "
            f"{r['success_theirs']['point']:.0%} | {ok['point']:+.0%} [{ok['low']:+.0%}, {ok['high']:+.0%}] | "
            f"{r['return_ours']:.2f} / {r['return_theirs']:.2f} | {ret['point']:+.2f} [{ret['low']:+.2f}, "
            f"{ret['high']:+.2f}] |"
        )
    return lines


def validation_table(validation: dict) -> list[str]:
    lines = [
        "| env | policy | episodes | gripper gap after 1 step (m) | largest gap (m) | median final gap (m) "
        "| success ours / theirs | return ours / theirs |",
        "|---|---|---:|---:|---:|---:|---|---|",
    ]
    for r in validation["runs"]:
        lines.append(
            f"| {r['env']} | {r['policy']} | {r['episodes']} | {r['gap_after_one_step_m']:.2g} | {r['gap_max_m']:.3f} "
            f"| {r['gap_final_median_m']:.2g} | {r['success_ours']:.0%} / {r['success_theirs']:.0%} "
            f"| {r['return_ours']:.1f} / {r['return_theirs']:.1f} |"
        )
    return lines


def speed_table(bench: dict) -> list[str]:
    lines = [
        "| env | env settings | parallel envs | env steps/s (all envs together) | compile (s) |",
        "|---|---|---:|---:|---:|",
    ]
    for r in bench["runs"]:
        if r["env"].startswith("fetch_"):
            if "overrides" not in r:  # measured before the env had solver settings: the originals then
                settings = "Gymnasium-Robotics' solver and contacts (before the env had settings)"
            else:
                settings = ", ".join(f"{k}={v}" for k, v in r["overrides"].items()) or "the defaults"
            lines.append(
                f"| {r['env']} | {settings} | {r['parallel_envs']:,} | {r['env_steps_per_s']:,.0f} | "
                f"{r['compile_s']:.0f} |"
            )
    return lines


def sweep_section(directory: str) -> list[str]:
    config = read_json(os.path.join(directory, "config.json"), "sweep config")
    results = read_json(os.path.join(directory, "results.json"), "sweep results")
    spec, rows = config["spec"], results["rows"]
    rel = os.path.relpath(directory, os.path.join(ROOT, "results", "fetch"))  # links from the page's folder
    k = rows[0]["final_evaluations"]
    lines = [
        f"### `{spec['name']}`",
        "",
        " ".join(spec["description"].split()),
        "",
        f"- Command: `{config['command']}`; the sweep's own report, with its curves: [{rel}/RESULTS.md]({rel}/RESULTS.md).",
        f"- Device: {config['device']}, {wall_text(config)}; seeds {', '.join(map(str, spec['seeds']))}.",
        *training_rate(directory, config),
        *learning_lines(directory, spec),
        f"- Each run's figure is {f'the mean over its last {k} evaluations' if k > 1 else 'its last evaluation'} "
        f"({dict(spec['train'])['total_steps']:,} steps per run); brackets: 95 % bootstrap "
        f"intervals over seeds; the reduction's bracket is at {_reduction_level(rows)}, as the verdict uses it"
        + (
            f". With {len(spec['seeds'])} seeds a percentile bootstrap is too narrow rather than too wide: the "
            "intervals and verdicts are provisional."
            if len(spec["seeds"]) < 20
            else "."
        ),
        "",
        "| algorithm | strategy | success | steady-state error (m), mean [95 %] | reduction vs no adviser | verdict |",
        "|---|---|---:|---|---|---|",
    ]
    for r in rows:
        sse = r["steady_state_error"]
        reduction = interval_text(r["reduction_interval"]) if "reduction_interval" in r else ""
        verdict = r["verdict"]["both"] if "verdict" in r else "baseline"  # the sweep's first question
        lines.append(
            f"| {r['algorithm']} | {r['strategy']} | {r['success_rate']['mean']:.0%} | {sse['mean']:.4f} "
            f"[{sse['mean_ci'][0]:.4f}, {sse['mean_ci'][1]:.4f}] | {reduction} | {verdict} |"
        )
    lines += ["", *antiwindup_lines(directory), "What it shows:", ""]
    for claim in results["claims"]:
        base = next(r for r in rows if r["algorithm"] == claim["algorithm"] and "verdict" not in r)
        success = base["success_rate"]["mean"]
        if success < LEARNT:
            lines.append(
                f"- {claim['env']}, {claim['algorithm']}: without an adviser the actors succeed in {success:.0%} of the "
                f"evaluation episodes at the end, under {LEARNT:.0%}: they have not learnt the task in this budget, so "
                "the advisers are compared on actors that do not solve it. This says nothing yet about AAC on the task."
            )
        elif claim["verdict"] == stats.TOO_FEW:
            lines.append(
                f"- {claim['env']}, {claim['algorithm']}: without an adviser the actors succeed in {success:.0%} and leave "
                f"{base['steady_state_error']['mean']:.4f} m; **{stats.TOO_FEW}** for a verdict ({claim['seeds']}; a "
                f"verdict needs {stats.MIN_SEEDS}): the strategy with the highest interval, {claim['best']}, reduces the "
                f"error by {interval_text(claim['reduction_interval'])}, the range of {claim['seeds']} seeds."
            )
        else:
            question = next(
                q for q in (config["spec"].get("claims") or [{"name": "reduces"}]) if q["name"] == claim["claim"]
            )
            lines.append(
                f"- {claim['env']}, {claim['algorithm']}: without an adviser the actors succeed in {success:.0%} and leave "
                f"{base['steady_state_error']['mean']:.4f} m; the verdict on '{question.get('question', claim['claim'])}': "
                f"**{claim['verdict']}**; deciding strategy: {claim['best']}, reduction "
                f"{interval_text(claim['reduction_interval'])}."
            )
    return lines


def wall_text(config: dict) -> str:
    """The sweep's wall time as its record measured it: a resumed sweep's is its last invocation's."""
    if config.get("resumed"):
        return (
            f"wall time {config['wall_time_s']:.0f} s in the invocation that finished it (a resumed sweep: the "
            "invocations before it are not in it)"
        )
    return f"wall time {config['wall_time_s']:.0f} s, compile included"


def _env_records(directory: str):
    """``(env, timing, metrics)`` of each env folder of a sweep."""
    for env in sorted(os.listdir(directory)):
        timing = os.path.join(directory, env, "timing.json")
        if os.path.isfile(timing):
            yield (
                env,
                read_json(timing, "sweep timing"),
                read_json(os.path.join(directory, env, "metrics.json"), "metrics"),
            )


def training_rate(directory: str, config: dict) -> list[str]:
    """Env steps per second of a sweep on an accelerator, over all its runs, from its timing records:
    the chunks its last invocation trained over that invocation's time for the env."""
    if config["device"] == "cpu":
        return []
    lines = []
    for env, timing, metrics in _env_records(directory):
        steps, runs = metrics["steps"], len(metrics["seeds"])
        first = timing.get("resumed_from_episode", 0)
        trained = (len(steps) - first) * (steps[0]) * runs
        lines.append(
            f"- Speed, {env}: its last invocation trained chunks {first + 1} to {len(steps)} ({trained:,} env steps "
            f"over {runs} runs) in {timing['wall_s']:.0f} s on the {timing['device']} (restore, updates and "
            f"evaluations included): {trained / timing['wall_s']:,.0f} env steps/s over all runs, "
            f"{trained / runs / timing['wall_s']:,.0f} a run. Its compile: {timing['compile_s']:.1f} s"
            + (" (from the persistent cache of the invocation before)" if first else "")
            + (
                " (cold: this sweep ran first on a freshly started machine, with no XLA compile cache and no warp "
                "kernel cache)"
                if os.path.basename(directory) in FRESH_MACHINE and not first
                else ""
            )
            + "."
            + first_chunk_text(timing)
        )
    return lines


def first_chunk_text(timing: dict) -> str:
    """How much longer the first chunk's training took than the median chunk (where the training clock
    was kept): on mjx-warp the first launch of each warp kernel compiles it, after XLA's compile."""
    import numpy as np

    clock = timing.get("chunk_clock_s")
    if not clock or len(clock) < 3:
        return ""
    chunks = np.diff(np.concatenate([[0.0], clock]))
    first, median = chunks[0], np.median(chunks[1:])
    where = (
        f"the first chunk holds the first launch of each warp kernel, which builds it, in its {first - median:.0f} s more"
        if first > BUILT_AHEAD * median
        else "no kernel build shows in the first chunk: warp reuses the kernels it built for an earlier run on the "
        "same machine"
    )
    return (
        f" Its training clock: the first chunk took {first:.0f} s, the median chunk {median:.0f} s ({where}); the "
        "clock counts every invocation's chunks."
    )


def _cell_groups(labels: list) -> dict:
    """``{training adviser: [run index, ...]}`` from a sweep env's run labels (``her|adviser|seedN``)."""
    groups = {}
    for i, label in enumerate(labels):
        groups.setdefault(label.split("|")[1], []).append(i)
    return groups


def learning_figure(directory: str, path: str) -> bool:
    """Success against env steps and (where the sweep recorded it) training seconds, the mean over
    seeds of each training adviser with every seed faint; False where there is nothing to draw."""
    import numpy as np

    from aac_jax.files import save_figure

    records = list(_env_records(directory))
    if not records:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(records), 2, figsize=(11, 3.6 * len(records)), squeeze=False)
    for row, (env, timing, metrics) in enumerate(records):
        steps = np.asarray(metrics["steps"])
        success = np.asarray(metrics["eval"]["success_rate"], dtype=float)[..., 0]  # no evaluation adviser
        training = np.asarray(metrics["train"]["train_success_rate"], dtype=float)
        clock = timing.get("chunk_clock_s")
        for (adviser, runs), colour in zip(_cell_groups(metrics["seeds"]).items(), ("C0", "C3", "C2", "C1")):
            for ax, x in ((axes[row, 0], steps), (axes[row, 1], np.asarray(clock) if clock else None)):
                if x is None:
                    continue
                ax.plot(x, success[runs].T, color=colour, alpha=0.2, lw=0.8)
                ax.plot(x, success[runs].mean(axis=0), color=colour, lw=2, label=f"train {adviser}, {len(runs)} seeds")
                ax.plot(x, training[runs].mean(axis=0), color=colour, lw=1.2, ls="--")
        axes[row, 0].set_xlabel("env steps per run")
        axes[row, 1].set_xlabel("training seconds (compile excluded)")
        for ax in axes[row]:
            ax.set_ylabel(f"{env}: success rate")
            ax.set_ylim(-0.02, 1.02)
            ax.axhline(0.9, color="grey", ls=":", lw=1)
        axes[row, 0].plot([], [], color="k", ls="--", lw=1.2, label="training episodes (dashed)")
        axes[row, 0].legend(fontsize=8, loc="upper left")
        if not clock:
            axes[row, 1].text(0.5, 0.5, "not recorded by this run\n(training clocks are kept since it ran)",
                              ha="center", va="center", transform=axes[row, 1].transAxes)  # fmt: skip
    save_figure(fig, path)
    return True


def learning_lines(directory: str, spec: dict) -> list[str]:
    """The learning-curve figure of a sweep on an accelerator, linked, with what it shows."""
    path = os.path.join(os.path.dirname(directory), f"learning_{os.path.basename(directory)}.png")
    if not os.path.isfile(path):
        return []
    import numpy as np

    lines = [
        f"- Learning curves: [{os.path.basename(path)}]({os.path.basename(path)}) (evaluation success without an "
        "evaluation adviser, against env steps and training seconds; each seed faint, their mean bold; dashed: the "
        "success of the training episodes, the behaviour policy's; the dotted line is the 90 % goal)."
    ]
    for env, _, metrics in _env_records(directory):
        training = np.asarray(metrics["train"]["train_success_rate"], dtype=float).mean(axis=0)
        lines.append(
            f"- {env}: the training episodes succeed in {training[0]:.1%} in the first chunk and {training[-1]:.1%} "
            f"in the last (the mean over {len(metrics['seeds'])} runs; {min(training):.1%} to {max(training):.1%} "
            "over the chunks)."
        )
    return lines


def antiwindup_lines(directory: str) -> list[str]:
    """The sweep's final weights under the advisers evaluated after it (``eval_advisers.json``: the
    authors' anti-windup grid, a kind the sweep's PID program cannot hold), each against the same
    weights without an adviser on the same evaluation episodes (the sweep's last evaluation), paired
    by seed, at a Bonferroni level over the advisers of each training adviser."""
    import numpy as np

    from aac_jax.advising.specs import spec_of
    from aac_jax.run.sweep import report as sweep_report

    path = os.path.join(directory, "eval_advisers.json")
    if not os.path.isfile(path):
        return []
    rows = read_json(path, "evaluation rows")["rows"]
    results = read_json(os.path.join(directory, "results.json"), "sweep results")["rows"]
    lines = [
        f"- The authors' anti-windup grid on each run's final weights (`{os.path.relpath(path, ROOT)}`, "
        "`aac-jax eval` after the sweep), against the same weights without an adviser on the same evaluation "
        "episodes (the sweep's last evaluation), paired by seed:",
        "",
    ]
    groups = {}
    for r in rows:
        groups.setdefault(r["runs"], []).append(r)
    levels = {sweep_report.level_text(1 - stats.ALPHA / len(g), len(g)) for g in groups.values()}
    lowered, raised, unclear = [], [], []
    lines += [
        "| training | evaluation adviser | success | steady-state error (m), mean [95 %] | reduction vs no "
        f"evaluation adviser, same weights [{' or '.join(sorted(levels))}] |",
        "|---|---|---:|---|---|",
    ]
    for label, group in groups.items():
        algorithm, trained = label.split(", train ", 1)
        base = next(
            x for x in results
            if x["algorithm"] == algorithm and spec_of(x["train_adviser"]).label == trained
            and spec_of(x["eval_adviser"]).is_identity
        )  # fmt: skip
        baseline = np.asarray(base["steady_state_error_snapshot"]["per_seed"])
        level = 1 - stats.ALPHA / len(group)
        lines.append(
            f"| {trained} | none: the same weights, the sweep's last evaluation | "
            f"{last_success(directory, base['env'], trained):.0%} | "
            f"{interval_text(stats.bootstrap(stats.mean, baseline), '.4f')} | |"
        )
        for r in group:
            advised = np.asarray(r["steady_state_error"]["per_run"])
            if advised.shape != baseline.shape:
                raise ValueError(f"{path}: {label} has {advised.size} runs, the sweep's baseline {baseline.size}")
            mean = stats.bootstrap(stats.mean, advised)
            cut = stats.bootstrap(stats.reduction, baseline, advised, level=level)
            (lowered if cut[1] > 0 else raised if cut[2] < 0 else unclear).append(f"{r['eval_label']} ({trained})")
            lines.append(
                f"| {trained} | {r['eval_label']} | {r['success_rate']['mean']:.0%} | "
                f"{interval_text(mean, '.4f')} | {interval_text(cut)} |"
            )
    said = lambda found: "; ".join(found) if found else "no adviser of the grid"  # noqa: E731
    return lines + [
        "",
        "On the same weights, by those intervals: the error is lower under "
        + said(lowered)
        + "; higher under "
        + said(raised)
        + f"; the other {len(unclear)} intervals straddle zero.",
        "",
    ]


def last_success(directory: str, env: str, trained: str) -> float:
    """The success at a sweep's last evaluation without an evaluation adviser, the mean over the runs
    trained under the adviser labelled ``trained``: the baseline of the advisers evaluated after it."""
    import numpy as np

    from aac_jax.advising.specs import spec_of

    metrics = read_json(os.path.join(directory, env, "metrics.json"), "metrics")
    (none,) = [i for i, a in enumerate(metrics["eval_advisers"]) if spec_of(a).is_identity]
    runs = _cell_groups(metrics["seeds"])[trained]
    return float(np.mean(np.asarray(metrics["eval"]["success_rate"])[runs, -1, none]))


def _reduction_level(rows: list) -> str:
    from aac_jax.run.sweep import report as sweep_report

    judged = [r for r in rows if "reduction_interval" in r]
    if not judged:
        return "no level (no strategy judged)"
    per_group = max(sum(1 for x in judged if x["algorithm"] == r["algorithm"]) for r in judged)
    return sweep_report.level_text(judged[0]["reduction_interval"]["level"], per_group)


def gpu_spec_summary(path: str) -> str:
    """A GPU spec's size, from the spec itself: envs per run, env steps a run, runs, and how often its
    header's command saves progress."""
    import re

    from aac_jax.run.sweep import spec as sweep_spec

    spec = sweep_spec.load_spec(os.path.join(ROOT, path))
    train = dict(spec.train)
    every = re.search(r"CHECKPOINT_EVERY=(\d+)", open(os.path.join(ROOT, path)).read())
    saved = f", progress saved every {int(every.group(1)) * train['eval_interval']:,} env steps" if every else ""
    runs = len(spec.seeds) * len(spec.train_advisers)
    return (
        f"`{path}` ({runs} runs of {train['num_envs']} envs and {train['total_steps']:,} env steps each on "
        f"{dict(train['env_overrides']).get('physics', 'mjx')}{saved})"
    )


def accelerator_sweeps() -> list[str]:
    """The finished sweep folders under results/fetch/ that ran on an accelerator."""
    return [
        d
        for d in sorted(
            os.path.dirname(p) for p in glob.glob(os.path.join(ROOT, "results", "fetch", "*", "results.json"))
        )
        if read_json(os.path.join(d, "config.json"), "sweep config")["device"] != "cpu"
    ]


def behaviour_lines() -> list[str]:
    """What the push actors do (results/fetch/push_behaviour.json, experiments/fetch_push_behaviour.py):
    per training adviser, the mean over runs of each per-episode count, beside random actions."""
    import numpy as np

    from aac_jax.advising.specs import spec_of

    path = os.path.join(ROOT, "results", "fetch", "push_behaviour.json")
    if not os.path.isfile(path):
        return []
    data = read_json(path, "push behaviour")
    groups = {}
    for r in data["rows"]:
        label = r["policy"] if "run" not in r else f"trained, train {spec_of(r['run']['train_adviser']).label}"
        groups.setdefault(label, []).append(r)
    lines = [
        "## What the push actors do",
        "",
        f"Each run's actor of `{data['run_dir']}` rolled out deterministically from {data['rows'][0]['episodes']} of "
        f"the env's random starts, beside uniformly random actions from the same starts (`{os.path.relpath(path, ROOT)}`: "
        f"`{data['command']}`, XLA flags `{data['xla_flags']}`; MJX's JAX backend (`physics={data['physics']}`) on the {data['device']}; the actors' sha256 "
        f"`{data['actors_sha256'][:16]}`, the file the sweep exported). Reached: the grip site came within "
        f"{data['reached_m'] * 100:.0f} cm of the block's centre; moved: the block got {data['moved_m'] * 100:.0f} cm "
        "from where the episode found it. Means over runs, their range in brackets.",
        "",
        "| policy | runs | episodes that reach the block | episodes that move the block | success | median closest "
        "approach (m) | median block displacement (m) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for label, rows in groups.items():
        cell = lambda key, fmt: (  # noqa: E731
            f"{np.mean([r[key] for r in rows]):{fmt}}"
            + ("" if len(rows) == 1 else f" [{min(r[key] for r in rows):{fmt}}, {max(r[key] for r in rows):{fmt}}]")
        )
        lines.append(
            f"| {label} | {len(rows)} | {cell('reached_block', '.0%')} | {cell('block_moved', '.0%')} | "
            f"{cell('success', '.0%')} | {cell('median_closest_approach_m', '.3f')} | "
            f"{cell('median_block_displacement_m', '.3f')} |"
        )
    return lines + [""]


def spec_folder(path: str) -> str:
    """Where a GPU spec's sweep is committed: results/fetch/ and its name less the ``fetch_`` prefix."""
    return os.path.join(ROOT, "results", "fetch", os.path.basename(path).removesuffix(".toml").removeprefix("fetch_"))


def not_run_lines() -> list[str]:
    """The GPU specs whose sweeps are not committed yet, and the measurements still to make."""
    pending = [s for s in GPU_SPECS if not os.path.isfile(os.path.join(spec_folder(s), "results.json"))]
    lines = ["## Not run yet", ""]
    if pending:
        lines += [
            "These sweeps wait for GPU time: " + "; ".join(gpu_spec_summary(s) for s in pending) + ". Each runs by the "
            "command in its header; one that saves progress is continued from its last progress checkpoint by the "
            "next call on the same warm machine.",
            "",
        ]
    return lines + [
        *goal_lines(),
        "",
        "Also not yet measured on a GPU: the JAX backend's whole step and physics of reach and pick-and-place at 1, "
        "256 and 16,384 envs.",
    ]


def goal_lines() -> list[str]:
    """Per task, how near its most-seeded GPU sweep came to the goal (90 % success at 8 seeds without
    an adviser): the mean over the sweep's final evaluations and the last evaluation alone."""
    from aac_jax.advising.specs import spec_of

    lines = []
    for env in ("fetch_push", "fetch_pick_and_place"):
        found = []
        for directory in accelerator_sweeps():
            config = read_json(os.path.join(directory, "config.json"), "sweep config")
            if env in config["spec"]["envs"]:
                found.append((len(config["spec"]["seeds"]), config["finished_at"], directory))
        if not found:
            lines.append(f"- {env}: no GPU sweep committed yet.")
            continue
        seeds, _, directory = max(found)
        rows = read_json(os.path.join(directory, "results.json"), "sweep results")["rows"]
        base = next(r for r in rows if r["env"] == env and "verdict" not in r)
        last = last_success(directory, env, spec_of(base["train_adviser"]).label)
        met = seeds >= GOAL_SEEDS and min(base["success_rate"]["mean"], last) >= GOAL_SUCCESS
        lines.append(
            f"- {env}, at its most seeds (`{os.path.relpath(directory, ROOT)}`, {seeds} seeds): without an adviser, "
            f"{base['success_rate']['mean']:.0%} success over the last {base['final_evaluations']} evaluations and "
            f"{last:.0%} at the last, against the goal of {GOAL_SUCCESS:.0%} at {GOAL_SEEDS} seeds: "
            + ("met." if met else "not met yet.")
        )
    return [
        f"How near each task came to being learnt ({GOAL_SUCCESS:.0%} success at {GOAL_SEEDS} seeds, both the mean "
        "over the final evaluations and the last evaluation):",
        "",
        *lines,
    ]


def markdown() -> str:
    validation = read_json(os.path.join(ROOT, "results", "fetch", "validation.json"), "Fetch validation")
    bench = read_json(os.path.join(ROOT, "results", "bench_envs.json"), "env benchmark")
    sweeps = sorted(os.path.dirname(p) for p in glob.glob(os.path.join(ROOT, "results", "fetch", "*", "results.json")))
    lines = [
        "# Fetch, trained here",
        "",
        "Gymnasium-Robotics' Fetch reach, push and pick-and-place as pure MJX goal envs (`envs/fetch.py`; what was "
        "changed so that MJX runs them is in [the tutorial](../../docs/tutorials/fetch.md)), trained with this package's "
        "own trainer. Made by `python experiments/fetch_report.py` from the committed files it names.",
        "",
        "## Against Gymnasium-Robotics",
        "",
        "The same actions from the same initial state in both simulators (`results/fetch/validation.json`, "
        f"`python experiments/fetch_validation.py`, XLA flags `{validation['xla_flags']}`). Gap: the distance between "
        "the two grippers (reach) or the two objects (push, pick-and-place).",
        "",
        *validation_table(validation),
        "",
        "Over more episodes (ours batched; the same starts and, for the random policy, the same actions), with "
        "paired-bootstrap intervals of the differences (ours minus Gymnasium-Robotics'):",
        "",
        *statistics_table(validation),
        "",
        "## Speed",
        "",
        f"`results/bench_envs.json` (`make bench-envs`), device {bench['device']}: one jitted step of random "
        "actions, batched with `vmap`.",
        "",
        *speed_table(bench),
        "",
        "## Does an adviser help a Fetch actor trained here?",
        "",
        "The authors' question, asked with the sound protocol: no adviser, evaluation-only advisers (as the "
        "authors do, on pretrained actors; see [the pretrained results](../pretrained/AUTHORS_PROTOCOL.md)), and "
        "training plus evaluation advisers (as the paper does), on the same seeds.",
        "",
    ]
    for directory in sweeps:
        lines += sweep_section(directory) + [""]
    lines += behaviour_lines()
    lines += gpu_section()
    lines += not_run_lines()
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True)
class Args:
    """Write (or check) results/fetch/FETCH.md from the committed Fetch results."""

    out: str = "results/fetch/FETCH.md"
    """The page to write."""
    check: bool = False
    """Only check that the page is current."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if not args.check:  # the figures first: the page links those that exist
        for directory in accelerator_sweeps():
            learning_figure(
                directory, os.path.join(os.path.dirname(directory), f"learning_{os.path.basename(directory)}.png")
            )
    text = markdown()
    return write_or_check_page(args.out, text, args.check, "the committed results")


if __name__ == "__main__":
    sys.exit(main())
