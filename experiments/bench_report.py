"""Render the measured tables of BENCHMARKS.md from the JSON that experiments/bench.py wrote.

The tables sit between ``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->`` markers; the
prose around them is kept.  Nothing in a table is typed by hand.

    python experiments/bench_report.py results/bench_gpu.json --before results/bench_gpu_before_speedups.json --cpu results/bench_cpu.json --doc BENCHMARKS.md
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import tomllib
from typing import Annotated, Optional

import tyro

from aac_jax.cli import parse_script, script_error
from aac_jax.errors import BadInput
from aac_jax.files import read_json, splice, write_json, write_text

CHUNK_STEPS = 1000  # env steps per timed chunk (bench.py's eval_interval)


def evaluation_of(row: dict, device: dict) -> str:
    """How a row's chunk evaluated: ``lockstep`` or ``separate``.  Rows written before bench.py
    recorded it are read from their changes, or else from what ``auto`` meant then: lockstep on an
    accelerator for the rows of runs since the speed changes (they carry a variant), separate before."""
    if "lockstep" in row:
        return "lockstep" if row["lockstep"] else "separate"
    mode = row.get("changes", {}).get("eval_mode")
    if mode in ("lockstep", "separate"):
        return mode
    return "lockstep" if "variant" in row and device.get("platform") != "cpu" else "separate"


def launches_per_step(row: dict) -> str:
    """Kernel launches per env step, the evaluation included: the static count of the whole chunk
    program (loops times their trip counts) over its 1,000 steps."""
    chunk = (row.get("hlo") or {}).get("per_chunk")
    return f"{chunk['total'] / CHUNK_STEPS:,.0f}" if chunk else "n/a"


def gpu_table(result: dict) -> str:
    device = result["device"]
    brax = result.get("brax") or {}
    brax_rate = brax.get("env_steps_per_s")
    lines = [
        f"Device: **{device['device_kind']}**, jax {device['jax']}. "
        + (
            "Commands (parts merged, later keys win): " + "; ".join(f"`{p}`" for p in result["parts"]) + "."
            if len(result.get("parts", [])) > 1
            else f"Command: `{' '.join(result.get('argv', []))}`."
        ),
        "",
    ]
    if brax_rate:
        lines += [
            f"Brax 0.14.2 SAC (`brax.training.agents.sac`), 1 env, UTD 1, batch 64, same env and widths: "
            f"**{brax_rate:,.0f} env steps/s = updates/s** (steady state, {brax['num_timesteps']:,} steps, "
            f"{brax['wall_s']:.1f} s in all, compile included).",
            "",
        ]
    lines += [
        "| seeds | buffer per seed | compile (s) | chunk (s) | env steps/s per seed | updates/s aggregate "
        "| vs Brax 1 env | peak device memory (GiB) |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in result["ours"]:
        if "skipped" in row:
            lines.append(f"| {row['seeds']} | skipped: {row['skipped']} | | | | | | |")
            continue
        chunk = statistics.median(row["chunk_s"])
        ratio = f"{row['updates_per_s_aggregate'] / brax_rate:,.1f}x" if brax_rate else "n/a"
        buffer = f"{row['buffer_size_per_seed']:,}" + (" (reduced to fit)" if row["buffer_reduced"] else "")
        peak = row.get("peak_bytes_in_use")
        peak_s = f"{peak / 2**30:.2f}" if peak else "n/a"
        lines.append(
            f"| {row['seeds']:,} | {buffer} | {row['compile_s']:.1f} | {chunk:.3f} | "
            f"{row['env_steps_per_s_per_seed']:,.0f} | {row['updates_per_s_aggregate']:,.0f} | {ratio} | "
            f"{peak_s} |"
        )
    modes = sorted({evaluation_of(r, device) for r in result["ours"] if "skipped" not in r})
    how = " / ".join(
        {
            "lockstep": "in lockstep with the training steps",
            "separate": "a separate 1,000-step rollout after the chunk",
        }[m]
        for m in modes
    )
    timed = {len(row["chunk_s"]) for row in result["ours"] if "chunk_s" in row}
    timed_s = " or ".join(str(n) for n in sorted(timed)) or "no"
    lines += [
        "",
        "Each chunk: 1,000 env steps + 1,000 SAC+HER updates per seed + the evaluation of 3 advisers x "
        f"3 goals x 1,000 steps ({how}); the {timed_s} timed chunks are the last of the 52-chunk schedule, "
        "and the chunk column is their median.",
    ]
    counted = [row for row in result["ours"] if (row.get("hlo") or {}).get("per_chunk")]
    if counted:
        lines += [
            "",
            "Kernel launches per env step, evaluation included (static count of the optimised HLO of the "
            "whole chunk, loops times their trip counts, over its 1,000 steps): "
            + ", ".join(f"{r['seeds']:,} seed{'' if r['seeds'] == 1 else 's'} {launches_per_step(r)}" for r in counted)
            + ".",
        ]
    if result.get("floor"):
        lines += ["", "| seeds | bare learner update alone: updates/s per seed | aggregate |", "|---:|---:|---:|"]
        for row in result["floor"]:
            lines.append(
                f"| {row['seeds']:,} | {row['updates_per_s_per_seed']:,.0f} | {row['updates_per_s_aggregate']:,.0f} |"
            )
        kernels = [r for r in result["floor"] if r.get("kernels_per_update")]
        if kernels:
            lines += [
                "",
                "Kernel launches per bare update: "
                + ", ".join(
                    f"{r['seeds']:,} seed{'' if r['seeds'] == 1 else 's'} {_kernels(r['kernels_per_update'])}"
                    for r in kernels
                )
                + ".",
            ]
    grid = result.get("grid")
    if grid:
        lines += [
            "",
            f"The paper's mass-spring-damper grid ({grid['runs']}, {grid['cells']} runs, "
            f"{grid['episodes']} episodes, 3 evaluation advisers after every episode), end to end as a user "
            f"runs it: **{grid['wall_s_end_to_end']:.1f} s**, of which {grid['compile_s']:.1f} s is "
            f"building and compiling.",
        ]
    return "\n".join(lines)


def _kernels(count: dict) -> str:
    if count.get("total", -1) < 0:
        return "n/a"
    return f"{count['total']} ({count['fusions']} + {count['library_calls']} + {count['other_kernels']})"


def _table(caption: str, head: str, align: str, rows) -> str:
    """``caption``, a blank line, then a markdown table: the ``head`` row, the ``align`` row, ``rows``."""
    return "\n".join([caption, "", head, align, *rows])


def cpu_table(result: dict) -> str:
    notes = sorted({row.get("note", "") for row in result["runs"]} - {""})
    caption = f"Device: {result['device']} ({result['cpu_count']} cores), jax {result['jax_version']}; "
    rows = [f"| {row['seeds']} | {row['compile_s']:.1f} | {row['env_steps_per_s_per_seed']:,.0f} | "
            f"{row['env_steps_per_s_aggregate']:,.0f} |" for row in result["runs"]]  # fmt: skip
    head = "| seeds | compile (s) | env steps/s per seed | aggregate |"
    return _table(caption + "; ".join(notes) + ".", head, "|---:|---:|---:|---:|", rows)


def variants_table(results: list) -> str:
    """One row per (run, seed count): A/B runs of XLA flags and scan unrolling, all from one command."""
    caption = (f"Device: **{results[0]['device']['device_kind']}**, jax {results[0]['device']['jax']}; all rows "
               "from one device command, one process per row group.")  # fmt: skip
    head = ("| variant | XLA_FLAGS (GPU part) | scan unroll | seeds | compile (s) | env steps/s per seed "
            "| updates/s aggregate | fusions + library calls in the chunk program |")  # fmt: skip
    lines = []
    for result in results:
        gpu_flags = " ".join(f for f in result.get("xla_flags", "").split() if "xla_gpu" in f) or "(none)"
        for row in result["ours"]:
            hlo = row.get("hlo", {})
            lines.append(
                f"| {result.get('tag') or 'default'} | `{gpu_flags}` | {row.get('scan_unroll', 1)} | "
                f"{row['seeds']} | {row['compile_s']:.1f} | {row['env_steps_per_s_per_seed']:,.0f} | "
                f"{row['updates_per_s_aggregate']:,.0f} | {hlo.get('fusions', 0)} + {hlo.get('custom_calls', 0)} |"
            )
        grid = result.get("grid")
        if grid:
            lines.append(
                f"| {result.get('tag')}: paper grid | `{gpu_flags}` | 1 | {grid['cells']} | {grid['compile_s']:.1f} "
                f"| end to end {grid['wall_s_end_to_end']:.1f} s | | |"
            )
    return _table(caption, head, "|---|---|---:|---:|---:|---:|---:|---:|", lines)


def quad_step_table(result: dict) -> str:
    caption = (f"Device: **{result['device']}**, jax {result['jax_version']} "
               "(`experiments/bench_quad_step.py`: a jitted rollout of random actions).")  # fmt: skip
    rows = [f"| {row['rigid_body']} | {row['batch']} | {row['ms_per_control_step']:.3f} | {row['compile_s']:.1f} |"
            for row in result["rows"]]  # fmt: skip
    head = "| rigid body | quadcopters (vmapped) | ms per control step (50 internal steps) | compile (s) |"
    return _table(caption, head, "|---|---:|---:|---:|", rows)


def sharding_table(result: dict) -> str:
    """The same driver unsharded and sharded over one device, pairwise (experiments/bench.py --devices 1)."""
    caption = (f"Device: **{result['device']['device_kind']}**, jax {result['device']['jax']}; one command "
               f"(`python {' '.join(result['argv'])}`).")  # fmt: skip
    lines, base = [], {}
    for row in result["sharding"]:
        rate = row["env_steps_per_s_per_seed"]
        if row["path"].endswith("unsharded"):
            base[row["seeds"]] = rate
            change = ""
        else:
            change = f"{100 * (rate / base[row['seeds']] - 1):+.1f}%"
        lines.append(f"| {row['seeds']} | {row['path']} | {row['compile_s']:.1f} | {rate:,.0f} | {change} |")
    head = "| seeds | path | compile (s) | env steps/s per seed | change vs unsharded |"
    return _table(caption, head, "|---:|---|---:|---:|---:|", lines)


PREDICTIONS = {
    "before: mjx.step, separate evaluation": "the starting point, remeasured in this run",
    "lockstep evaluation only": "1 seed: the evaluation's 1,000-step chain goes, so about 1.6-1.9x "
    "(the chain was about half the chunk); 256 seeds: small, compute-bound",
    "closed-form env step only": "1 seed: two MJX RK4 steps of ~100 kernels each per step become ~2 fused "
    "kernels, so 1.5-2x; compile about halved",
    "both, but a separate actor pass per loss": "the update without the shared actor pass over [s'; s]: "
    "3 matmuls and their fusions more per update, so 5-10 % slower",
    "default": "all three together: 1 seed at about 1/(update + a few us), 3-4x the start",
    "closed-form step and lockstep evaluation": "the default before this run, kept as a row",
}


ADOPTED = {
    "lockstep evaluation only": "no, at this run; `auto` on an accelerator again since the second lease",
    "closed-form env step only": "yes: closed-form step; separate rollouts the default until the second lease",
    "closed-form step and lockstep evaluation": "no, at this run; `auto` on an accelerator since the second lease",
    "both, but a separate actor pass per loss": "no (the shared pass is)",
}


def changes_table(result: dict) -> str:
    """The changes tried: each variant's rows and the default's rows at the same seed counts, one run."""
    rows = result.get("changes") or []
    seeds = sorted({r["seeds"] for r in rows})
    default = [r for r in result["ours"] if r.get("seeds") in seeds and "skipped" not in r]
    before = {r["seeds"]: r["env_steps_per_s_per_seed"] for r in rows if r["variant"].startswith("before")}
    lines = [
        f"Device: **{result['device']['device_kind']}**, jax {result['device']['jax']}; same run as the table "
        "above (`results/bench_gpu.json`, key `changes`).",
        "",
        "| change | prediction | seeds | compile (s) | env steps/s per seed | vs before | kernel launches per env "
        "step, evaluation included | adopted |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for row in rows + [dict(r, variant="default") for r in default]:
        name = row["variant"]
        rate = row["env_steps_per_s_per_seed"]
        change = f"{rate / before[row['seeds']]:.2f}x" if row["seeds"] in before else ""
        if name == "default":
            mode = evaluation_of(row, result["device"])
            label = f"the default of this run: all three ({mode} evaluation)"
            adopted = (
                "yes: the default"
                if mode == "separate"
                else "replaced at this run; `auto` on an accelerator again since the second lease"
            )
        else:
            label = name
            adopted = "start" if name.startswith("before") else ADOPTED.get(name, "yes")
        lines.append(
            f"| {label} | {PREDICTIONS.get(name, '')} | {row['seeds']:,} | {row['compile_s']:.1f} | "
            f"{rate:,.0f} | {change} | {launches_per_step(row)} | {adopted} |"
        )
    return "\n".join(lines)


def precision_table(result: dict) -> str:
    """Matmul precision: speed at each seed count, and what the paper grid learnt under each."""
    default = {r["seeds"]: r for r in result["ours"] if "skipped" not in r}
    lines = [
        f"Device: **{result['device']['device_kind']}**, jax {result['device']['jax']}; "
        "`results/bench_gpu.json`, keys `precision` and `precision_grid` (its `parts` key lists the commands).",
        "",
        "| matmul precision | seeds | env steps/s per seed | updates/s aggregate | vs default |",
        "|---|---:|---:|---:|---:|",
    ]
    for row in [
        dict(r, variant="default") for s, r in default.items() if s in {p["seeds"] for p in result.get("precision", [])}
    ] + result.get("precision", []):
        base = default.get(row["seeds"])
        ratio = f"{row['updates_per_s_aggregate'] / base['updates_per_s_aggregate']:.2f}x" if base else ""
        lines.append(
            f"| {row['variant']} | {row['seeds']:,} | {row['env_steps_per_s_per_seed']:,.0f} | "
            f"{row['updates_per_s_aggregate']:,.0f} | {ratio} |"
        )
    grids = ([dict(result["grid"], label="default")] if result.get("grid") else []) + [
        dict(g, label=g["changes"].get("matmul_precision", "?")) for g in result.get("precision_grid", [])
    ]
    if grids:
        lines += [
            "",
            "What the paper grid learnt (final evaluation, sound steady-state error under the PID2 "
            "evaluation adviser, mean +- std over the 5 seeds of each of the 6 training strategies):",
            "",
            "| matmul precision | " + " | ".join(_strategy_names(grids[0])) + " | wall (s) |",
            "|---|" + "---:|" * (len(_strategy_names(grids[0])) + 1),
        ]
        for g in grids:
            cells = _strategy_sse(g)
            lines.append(
                f"| {g['label']} | "
                + " | ".join(f"{m:.4f} +- {s:.4f}" for m, s in cells)
                + f" | {g['wall_s_end_to_end']:.1f} |"
            )
    return "\n".join(lines)


def _strategy_names(grid: dict) -> list:
    return [f"{her} / {adv}" for her in ("none", "future") for adv in ("naive", "PID1", "PID2")]


def _strategy_sse(grid: dict) -> list:
    seeds = grid.get("seeds_per_strategy", 5)
    sse = [cell[-1] for cell in grid["final_sse_by_cell"]]  # the last evaluation adviser: PID2-eval
    groups = [sse[i : i + seeds] for i in range(0, len(sse), seeds)]
    return [(statistics.fmean(g), statistics.pstdev(g)) for g in groups]


def goals_table(result: dict) -> str:
    """The issue's goals, met or by how much missed, computed from the run: for the run's default and
    for the change adopted in it (``closed-form env step only``: closed-form step, separate rollouts)."""
    device = result["device"]
    brax = (result.get("brax") or {}).get("env_steps_per_s")
    ours = {r["seeds"]: r for r in result["ours"] if "skipped" not in r}
    adopted = {r["seeds"]: r for r in result.get("changes", []) if r["variant"] == "closed-form env step only"}
    floor = {r["seeds"]: r for r in result.get("floor", [])}
    cache = {r["cache"]: r for r in result.get("grid_cache", [])}
    sweep = {r["cache"]: r for r in result.get("sweep", [])}
    unmeasured = "not measured", None
    rows = []

    def verdict(value, goal, higher_is_better=True):
        if value is None:
            return "not known"
        met = value >= goal if higher_is_better else value <= goal
        if met:
            return "yes"
        return f"no: missed by {goal / value if higher_is_better else value / goal:.2f}x"

    def add(goal, target, higher, default, change, why=""):
        (text_d, value_d), (text_c, value_c) = default, change
        rows.append(
            f"| {goal} | {text_d} | {verdict(value_d, target, higher)} | {text_c} | "
            f"{verdict(value_c, target, higher)} | {why} |"
        )

    def vs_brax(table, seeds):
        row = table.get(seeds)
        if not (brax and row):
            return unmeasured
        ratio = row["updates_per_s_aggregate"] / brax
        return f"{ratio:,.2f}x ({row['updates_per_s_aggregate']:,.0f} against {brax:,.0f}/s)", ratio

    def of_floor(table, seeds):
        row, bare = table.get(seeds), floor.get(seeds)
        if not (row and bare):
            return unmeasured
        share = row["updates_per_s_aggregate"] / bare["updates_per_s_aggregate"]
        return (
            f"{100 * share:.0f} % ({row['updates_per_s_aggregate']:,.0f} of {bare['updates_per_s_aggregate']:,.0f}/s)",
            share,
        )

    def bare_vs_brax(seeds):
        bare = floor.get(seeds)
        if not (brax and bare):
            return ""
        where = "one seed" if seeds == 1 else f"{seeds:,} seeds"
        return f"the bare update alone runs at {bare['updates_per_s_aggregate'] / brax:,.1f}x Brax at {where}"

    add("one seed >= 3x Brax's 1-env rate", 3, True, vs_brax(ours, 1), vs_brax(adopted, 1), bare_vs_brax(1))
    add("256 seeds >= 300x Brax's 1-env rate", 300, True, vs_brax(ours, 256), vs_brax(adopted, 256), bare_vs_brax(256))
    add("256 seeds >= 80 % of the bare-update floor", 0.8, True, of_floor(ours, 256), of_floor(adopted, 256))
    for label, key, goal in (("MSD grid <= 40 s cold", "cold", 40), ("MSD grid <= 20 s, warm cache", "warm", 20)):
        row = cache.get(key)
        measured = (
            (
                f"{row['process_wall_s']:.1f} s, process start to end ({row['wall_s_end_to_end']:.1f} s in the "
                f"process, {row['compile_s']:.1f} s of it building and compiling)",
                row["process_wall_s"],
            )
            if row
            else unmeasured
        )
        why = (
            f"{row['process_wall_s'] - row['wall_s_end_to_end']:.1f} s of the process is outside the grid's own clock "
            f"(interpreter start, imports, device start-up, exit), {row['compile_s']:.1f} s building and compiling"
            if row
            else ""
        )
        add(label, goal, False, measured, unmeasured, why)
    row = sweep.get("cold")
    measured = (
        (
            f"{row['process_wall_s']:.1f} s (warm: {sweep.get('warm', {}).get('process_wall_s', float('nan')):.1f} s)",
            row["process_wall_s"],
        )
        if row
        else unmeasured
    )
    slowest = (
        "envs run one after another: "
        + ", ".join(
            f"{env} {t['wall_s']:.0f} s ({t['compile_s']:.0f} s compiling)" for env, t in row["per_env"].items()
        )
        if row
        else ""
    )
    add("whole paper sweep <= 120 s cold", 120, False, measured, unmeasured, slowest)

    def compile_range(table):
        if not table:
            return unmeasured
        worst = max(r["compile_s"] for r in table.values())
        best = min(r["compile_s"] for r in table.values())
        span = f"{worst:.1f}" if f"{best:.1f}" == f"{worst:.1f}" else f"{best:.1f}-{worst:.1f}"
        return f"{span} s ({', '.join(f'{n:,}' for n in sorted(table))} seeds)", worst

    add("compile of one training program <= 15 s", 15, False, compile_range(ours), compile_range(adopted))
    modes = sorted({evaluation_of(r, device) for r in ours.values()})
    return "\n".join(
        [
            f"Device: **{device['device_kind']}**; computed from `results/bench_gpu.json`.",
            "",
            f"| goal | the run's default ({'/'.join(modes)} evaluation) | met? | closed-form step, separate "
            "rollouts (the default from this lease to the second) | met? | where the bound is |",
            "|---|---|---|---|---|---|",
        ]
        + rows
    )


def bounds_text(result: dict) -> str:
    """Where the time of a training step goes, computed from the run: the step against the bare update,
    for the run's default and for the change adopted in it (``closed-form env step only``)."""
    device = result["device"]
    floor = {r["seeds"]: r for r in result.get("floor", [])}
    rows = [r for r in result["ours"] if "skipped" not in r and r["seeds"] in floor]
    rows += [
        r for r in result.get("changes", []) if r["variant"] == "closed-form env step only" and r["seeds"] in floor
    ]
    lines = [f"Device: **{device['device_kind']}**; computed from `results/bench_gpu.json`.", ""]
    for row in rows:
        seeds, bare = row["seeds"], floor[row["seeds"]]
        step_us = 1e6 / row["env_steps_per_s_per_seed"]
        update_us = 1e6 / bare["updates_per_s_per_seed"]
        lines.append(
            f"- {seeds:,} seed{'' if seeds == 1 else 's'}, {evaluation_of(row, device)} evaluation: one training step of "
            f"{'the seed' if seeds == 1 else 'all seeds at once'} (env step, update and its share of the evaluation) "
            f"takes {step_us:,.0f} us of wall time, {launches_per_step(row)} kernel launches; "
            f"the bare update alone {update_us:,.0f} us ({bare['kernels_per_update'].get('total', 'n/a')} launches), "
            f"{100 * update_us / step_us:.0f} % of the step."
        )
    return "\n".join(lines)


def adopted_text(result: dict, profile: Optional[dict]) -> str:
    """The change this run made, in numbers from the run: separate rollouts against the lockstep
    default at each seed count measured both ways, and the profiled launches of each mode."""
    device = result["device"]
    lockstep = {r["seeds"]: r for r in result["ours"] if "skipped" not in r and evaluation_of(r, device) == "lockstep"}
    separate = {r["seeds"]: r for r in result.get("changes", []) if r["variant"] == "closed-form env step only"}
    both = sorted(set(lockstep) & set(separate))
    if not both:
        return "This run has no lockstep default beside separate rollouts at the same seed count."
    parts = [
        f"{n:,} seed{'' if n == 1 else 's'}: {separate[n]['env_steps_per_s_per_seed']:,.0f} against "
        f"{lockstep[n]['env_steps_per_s_per_seed']:,.0f} env steps/s per seed "
        f"({separate[n]['env_steps_per_s_per_seed'] / lockstep[n]['env_steps_per_s_per_seed'] - 1:+.0%}), "
        f"compile {separate[n]['compile_s']:.1f} s against {lockstep[n]['compile_s']:.1f} s"
        for n in both
    ]
    text = (
        f"Device: **{device['device_kind']}**. Separate rollouts against lockstep, closed-form step: "
        + "; ".join(parts)
        + "."
    )
    if profile:
        one = {r["changes"].get("eval_mode", "lockstep"): r for r in profile["runs"] if r["seeds"] == 1}
        if {"lockstep", "separate"} <= set(one):
            text += (
                f" Profiled at one seed: {one['lockstep']['kernels_per_chunk']:,.0f} launches a chunk in lockstep, "
                f"{one['separate']['kernels_per_chunk']:,.0f} in separate rollouts, "
                f"{one['lockstep']['mean_kernel_us']:.1f} and {one['separate']['mean_kernel_us']:.1f} us each on average."
            )
    return text


def profile_table(profile: dict) -> str:
    """The device trace of whole chunks (experiments/profile_gpu.py): launches, their mean length,
    how busy the device was, and the kernels that take the most of its time."""
    lines = [
        f"Device: **{profile['device']}**, jax {profile['jax']}; `results/profile_gpu.json` "
        "(`experiments/profile_gpu.py`, a `jax.profiler` trace of whole 1,000-step chunks).",
        "",
        "| evaluation | seeds | chunk under the profiler (s) | kernels a chunk | mean kernel (us) | device busy "
        "| the kernels with the most device time |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for row in sorted(profile["runs"], key=lambda r: (r["seeds"], r["variant"])):
        mode = row["changes"].get("eval_mode") or ("lockstep" if profile.get("platform") != "cpu" else "separate")
        label = mode if row["changes"] else f"{mode} (`auto` when profiled)"
        top = ", ".join(f"`{t['name'][:32]}` {100 * t['share']:.0f} %" for t in row["top"][:3])
        lines.append(
            f"| {label} | {row['seeds']:,} | {row['chunk_s']:.3f} | {row['kernels_per_chunk']:,.0f} | "
            f"{row['mean_kernel_us']:.1f} | {100 * row['busy_fraction']:.0f} % | {top} |"
        )
    return "\n".join(lines)


def spec_eval_mode(spec: str) -> str:
    """The ``eval_mode`` a sweep spec sets in its ``[train]`` table (``auto`` when it sets none)."""
    path = spec if spec.endswith(".toml") else spec + ".toml"
    if not os.path.exists(path):
        return "auto"
    with open(path, "rb") as f:
        return tomllib.load(f).get("train", {}).get("eval_mode", "auto")


def auto_meant(result: dict) -> Optional[str]:
    """What ``eval_mode=auto`` resolved to in a run, read from its own rows (None without rows)."""
    ours = [r for r in result.get("ours", []) if "skipped" not in r]
    return evaluation_of(ours[0], result["device"]) if ours else None


def sweep_table(result: dict) -> str:
    """The grid and the sweeps in fresh processes, each with its spec's eval_mode (``auto``: what it
    resolved to in that run, read from the run's own rows)."""
    meant = f"auto ({auto_meant(result)} then)" if auto_meant(result) else "auto"

    def mode(spec):
        setting = spec_eval_mode(spec)
        return meant if setting == "auto" else setting

    lines = [
        f"Device: **{result['device']['device_kind']}**; fresh processes sharing one new compilation cache.",
        "",
        "| run | spec's eval_mode | cache | wall, process start to end (s) | per env: compile / total (s) |",
        "|---|---|---|---:|---|",
    ]
    for row in result.get("grid_cache", []):
        lines.append(
            f"| MSD grid ({row['cells']} runs x {row['episodes']} episodes) | {meant} | {row['cache']} | "
            f"{row['process_wall_s']:.1f} | {row['compile_s']:.1f} / {row['wall_s_end_to_end']:.1f} |"
        )
    for row in result.get("sweep", []):
        per_env = ", ".join(f"{env} {t['compile_s']:.1f} / {t['wall_s']:.1f}" for env, t in row["per_env"].items())
        lines.append(
            f"| `aac-jax sweep {row['spec']}` | {mode(row['spec'])} | {row['cache']} | "
            f"{row['process_wall_s']:.1f} | {per_env} |"
        )
    return "\n".join(lines)


def modes_text(result: dict) -> str:
    """The sweep timed cold in each evaluation mode on one machine, per env, from the lease's rows."""
    meant = auto_meant(result) or "auto"
    cold = {}
    for row in result.get("sweep", []):
        if row["cache"] == "cold":
            mode = spec_eval_mode(row["spec"])
            cold[meant if mode == "auto" else mode] = row
    if not {"lockstep", "separate"} <= set(cold):
        return "This lease has no cold sweep in both evaluation modes."
    lock, sep = cold["lockstep"], cold["separate"]
    per_env = "; ".join(
        f"{env} {sep['per_env'][env]['wall_s']:.0f} s against {t['wall_s']:.0f} s" for env, t in lock["per_env"].items()
    )
    return (
        f"Device: **{result['device']['device_kind']}**, one machine. The paper sweep cold, process start to end: "
        f"**{sep['process_wall_s']:.1f} s in separate rollouts, {lock['process_wall_s']:.1f} s in lockstep** "
        f"({sep['process_wall_s'] / lock['process_wall_s']:.2f}x); per env, separate against lockstep: {per_env}."
    )


def lease_goals_table(result: dict) -> str:
    """The goals against one lease without the changes-tried rows: its default's rows, its grid in
    fresh processes, and each sweep it timed cold (by the eval_mode its spec sets)."""
    brax = (result.get("brax") or {}).get("env_steps_per_s")
    ours = {r["seeds"]: r for r in result["ours"] if "skipped" not in r}
    floor = {r["seeds"]: r for r in result.get("floor", [])}
    meant = auto_meant(result) or "unknown"
    rows = []

    def add(goal, text, value, target, higher=True, why=""):
        met = value >= target if higher else value <= target
        missed = target / value if higher else value / target
        rows.append(f"| {goal} | {text} | {'yes' if met else f'no: missed by {missed:.2f}x'} | {why} |")

    for seeds, target in ((1, 3), (256, 300)):
        row, bare = ours.get(seeds), floor.get(seeds)
        if brax and row:
            ratio = row["updates_per_s_aggregate"] / brax
            why = f"the bare update alone: {bare['updates_per_s_aggregate'] / brax:,.1f}x Brax" if bare else ""
            text = f"{ratio:,.2f}x ({row['updates_per_s_aggregate']:,.0f} against {brax:,.0f}/s, {meant} evaluation)"
            add(f"{'one seed' if seeds == 1 else '256 seeds'} >= {target}x Brax's 1-env rate", text, ratio, target,
                why=why)  # fmt: skip
    row, bare = ours.get(256), floor.get(256)
    if row and bare:
        share = row["updates_per_s_aggregate"] / bare["updates_per_s_aggregate"]
        text = (
            f"{100 * share:.0f} % ({row['updates_per_s_aggregate']:,.0f} of {bare['updates_per_s_aggregate']:,.0f}/s)"
        )
        add("256 seeds >= 80 % of the bare-update floor", text, share, 0.8)
    for row in result.get("grid_cache", []):
        target = 40 if row["cache"] == "cold" else 20
        text = (
            f"{row['process_wall_s']:.1f} s, process start to end ({row['compile_s']:.1f} s building and compiling; "
            f"{meant} evaluation)"
        )
        add(f"MSD grid <= {target} s, {row['cache']} cache", text, row["process_wall_s"], target, higher=False)
    for row in result.get("sweep", []):
        if row["cache"] == "cold":
            per_env = ", ".join(f"{env} {t['wall_s']:.0f} s" for env, t in row["per_env"].items())
            mode = spec_eval_mode(row["spec"])
            mode = f"auto, {meant} then" if mode == "auto" else mode
            text = f"{row['process_wall_s']:.1f} s (`{row['spec']}`, eval_mode {mode})"
            add("whole paper sweep <= 120 s cold", text, row["process_wall_s"], 120, higher=False,
                why=f"envs one after another: {per_env}")  # fmt: skip
    if ours:
        worst = max(r["compile_s"] for r in ours.values())
        span = f"{min(r['compile_s'] for r in ours.values()):.1f}-{worst:.1f} s ({', '.join(f'{n:,}' for n in sorted(ours))} seeds)"
        add("compile of one training program <= 15 s", span, worst, 15, higher=False)
    return "\n".join(
        [
            f"Device: **{result['device']['device_kind']}**; computed from `results/bench_gpu_lease2.json`.",
            "",
            "| goal | measured | met? | where the bound is |",
            "|---|---|---|---|",
        ]
        + rows
    )


# ---- the update at the hardware's limit: the roofline, the peers, the update's variants, envs per seed ----------------------


def _roofline_row(label: str, seeds: int, per_seed_rate: float, kernels: int, cost: dict, ceilings: dict) -> str:
    """One measured row against its three bounds: the time of one batched update (all ``seeds``)."""
    measured = 1.0 / per_seed_rate
    launch = kernels * ceilings["launch"]["seconds_per_kernel"]
    memory = seeds * cost["bytes"] / ceilings["copy_bytes_per_s"]
    compute = seeds * cost["flops"] / ceilings["matmul_flops_per_s_float32"]
    bound = max(launch, memory, compute)
    name = {launch: "launches", memory: "memory", compute: "compute"}[bound]
    return (
        f"| {label} | {seeds:,} | {measured * 1e6:,.1f} | {kernels:,} | {launch * 1e6:,.1f} | "
        f"{memory * 1e6:,.1f} | {compute * 1e6:,.1f} | {name} | {bound / measured:.0%} |"
    )


def roofline_table(result: dict) -> str:
    ceilings, cost = result["ceilings"], result["update_cost"]
    xla = result.get("xla_update_cost", {})
    parts = ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in cost["breakdown"].items())
    lines = [
        f"Device: **{result['device']['device_kind']}**, measured in the same run: copy bandwidth "
        f"**{ceilings['copy_bytes_per_s'] / 1e9:,.0f} GB/s** (a {ceilings['copy_gib']:g} GiB elementwise pass, "
        f"bytes read plus written), matmul **{ceilings['matmul_flops_per_s_float32'] / 1e12:,.1f} TFLOP/s** float32 "
        f"({ceilings['matmul_flops_per_s_bfloat16'] / 1e12:,.1f} bfloat16; {ceilings['matmul_n']}-wide products), "
        f"**{ceilings['launch']['seconds_per_kernel'] * 1e6:.2f} us per kernel** in a scan of "
        f"{ceilings['launch']['kernels_per_iteration']} small dependent kernels.",
        "",
        f"One update of one run, counted from the shapes (`aac_jax/bench/roofline.py`): "
        f"**{cost['flops'] / 1e6:.1f} MFLOP** of matmuls, **{cost['bytes'] / 1e6:.2f} MB** that must move "
        f"({parts}), {cost['parameters']:,} learnt parameters."
        + (
            " XLA's own count of the same update (built with a 2,000-row buffer, so its gathers charge little): "
            + ", ".join(
                f"{n} run(s) {v['flops'] / 1e6:,.1f} MFLOP and {v['bytes'] / 1e6:,.1f} MB" for n, v in xla.items()
            )
            + " (its bytes count every fusion's operands and results, activations included: an upper bound)."
            if xla
            else ""
        ),
        "",
        "| row | seeds | measured us per update | kernels per update | launch bound us | memory bound us | "
        "compute bound us | binding | reached |",
        "|---|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for row in result.get("floor", []):
        kernels = row["kernels_per_update"]["total"]
        lines.append(_roofline_row("bare update", row["seeds"], row["updates_per_s_per_seed"], kernels, cost, ceilings))
    for row in result.get("ours", []):
        if "skipped" in row:
            continue
        kernels = row["hlo"]["per_step"]["total"]
        label = "training step (env, replay, evaluation and update)"
        lines.append(_roofline_row(label, row["seeds"], row["updates_per_s_per_seed"], kernels, cost, ceilings))
    lines += [
        "",
        "*measured*: one batched update (all seeds at once), 1 / (updates/s per seed); *kernels*: launches in one "
        "update (bare) or one training step (the chunk's loop body), from the compiled HLO; *reached*: the "
        "binding bound over the measured time (100 %: at the bound; above it, the row's kernels average less "
        "than the probe's launch time, which is an estimate).",
    ]
    return "\n".join(lines)


def valid_rejax(result: dict) -> list:
    """rejax rows timed with the single-compile check (rows without it compiled in every timed call)."""
    return [row for row in result.get("rejax", []) if row.get("compiled_once")]


def peers_table(result: dict) -> str:
    device = result["device"]["device_kind"]
    brax = (result.get("brax") or {}).get("env_steps_per_s")
    ours = {row["seeds"]: row for row in result.get("ours", []) if "skipped" not in row}
    lines = [
        f"Device: **{device}**, one run. rejax 0.1.3 SAC (`jax.jit(jax.vmap(train))` over seeds; gymnax "
        "Pendulum-v1, 1 env, UTD 1, batch 64, two hidden layers of 128 with SELU as ours, 45 x 200 evaluation steps after every 1,000), "
        "timed over whole 1,000-step calls after one call that fills and compiles:",
        "",
        "| peer | buffer | seeds | env steps/s per seed | aggregate | ours (1e6 buffer) aggregate, same seeds | ours / peer |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    if brax:
        mine = ours.get(1)
        ratio = f"{mine['env_steps_per_s_aggregate'] / brax:.2f}x" if mine else "n/a"
        mine_text = f"{mine['env_steps_per_s_aggregate']:,.0f}" if mine else "n/a"
        lines.append(f"| Brax 0.14.2 SAC, 1 env | 1,000,000 | 1 | {brax:,.0f} | {brax:,.0f} | {mine_text} | {ratio} |")
    for row in valid_rejax(result):
        mine = ours.get(row["seeds"])
        mine_text = f"{mine['env_steps_per_s_aggregate']:,.0f}" if mine else "not timed"
        ratio = f"{mine['env_steps_per_s_aggregate'] / row['env_steps_per_s_aggregate']:.2f}x" if mine else "n/a"
        lines.append(
            f"| rejax 0.1.3 SAC | {row['buffer_size']:,} | {row['seeds']:,} | {row['env_steps_per_s_per_seed']:,.0f} | "
            f"{row['env_steps_per_s_aggregate']:,.0f} | {mine_text} | {ratio} |"
        )
    return "\n".join(lines)


def update_variants_table(result: dict) -> str:
    floors = {row["seeds"]: row for row in result.get("floor", [])}
    ours = {row["seeds"]: row for row in result.get("ours", []) if "skipped" not in row}
    lines = [
        "| change | seeds | bare update /s per seed (default) | kernels per update (default) | "
        "training env steps/s per seed (default) | SSE, no adviser, after the timed chunks (default) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for pair in result.get("update_variants", []):
        floor, row = pair["floor"], pair["ours"]
        base_floor, base = floors.get(floor["seeds"], {}), ours.get(row["seeds"], {})
        lines.append(
            f"| {row['variant'].replace('|', '/')} | {row['seeds']:,} | {floor['updates_per_s_per_seed']:,.0f} "
            f"({base_floor.get('updates_per_s_per_seed', float('nan')):,.0f}) | {floor['kernels_per_update']['total']} "
            f"({(base_floor.get('kernels_per_update') or {}).get('total', 'n/a')}) | "
            f"{row['env_steps_per_s_per_seed']:,.0f} ({base.get('env_steps_per_s_per_seed', float('nan')):,.0f}) | "
            f"{row['final_sse_no_adviser']:.4f} ({base.get('final_sse_no_adviser', float('nan')):.4f}) |"
        )
    lines += [
        "",
        "*SSE after the timed chunks*: the runs train chunk 0 and the last timed chunks only (4 of 52), so the "
        "column says the variant runs and stays finite; it is not a learning result.",
    ]
    return "\n".join(lines)


def _added_flags(row: dict, base: str) -> str:
    """The flags a variant adds to the run's own (which set only XLA:CPU's, on any machine)."""
    return " ".join(flag for flag in row["xla_flags"].split() if flag not in base.split())


def xla_variants_table(result: dict) -> str:
    floors = {row["seeds"]: row for row in result.get("floor", [])}
    ours = {row["seeds"]: row for row in result.get("ours", []) if "skipped" not in row}
    lines = [
        "| XLA setting | flags | 1-seed training env steps/s | bare update /s, 1 seed | kernels per training step |",
        "|---|---|---:|---:|---:|",
    ]
    base_flags = result.get("xla_flags", "")
    if 1 in ours and 1 in floors:
        lines.append(
            "| default (the rows above) | XLA's own | "
            f"{ours[1]['env_steps_per_s_per_seed']:,.0f} | {floors[1]['updates_per_s_per_seed']:,.0f} | "
            f"{ours[1]['hlo']['per_step']['total']} |"
        )
    for row in result.get("xla_variants", []):
        if "failed" in row:
            reason = row["failed"].strip().splitlines()[-1][:160].replace("|", "/")
            lines.append(f"| {row['variant']} | `{_added_flags(row, base_flags)}` | failed: {reason} | | |")
            continue
        mine, floor = row["ours"][0], row["floor"][0]
        lines.append(
            f"| {row['variant']} | `{_added_flags(row, base_flags)}` | {mine['env_steps_per_s_per_seed']:,.0f} | "
            f"{floor['updates_per_s_per_seed']:,.0f} | {mine['hlo']['per_step']['total']} |"
        )
    return "\n".join(lines)


def num_envs_table(result: dict) -> str:
    ours = {row["seeds"]: row for row in result.get("ours", []) if "skipped" not in row}
    lines = [
        "| envs per seed | seeds | env steps/s per seed | updates/s per seed | aggregate env steps/s | "
        "1 env per seed, same seeds (env steps/s per seed) |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for row in result.get("num_envs", []):
        base = ours.get(row["seeds"], {})
        lines.append(
            f"| {row['changes']['num_envs']} | {row['seeds']:,} | {row['env_steps_per_s_per_seed']:,.0f} | "
            f"{row['updates_per_s_per_seed']:,.0f} | {row['env_steps_per_s_aggregate']:,.0f} | "
            f"{base.get('env_steps_per_s_per_seed', float('nan')):,.0f} |"
        )
    return "\n".join(lines)


def _ratio(value: float) -> str:
    """An update-to-data ratio as people write it: 1, 0.5, or 1/128."""
    if value < 1 and abs(1 / value - round(1 / value)) < 1e-9:
        return f"1/{round(1 / value)}"
    return f"{value:g}"


def learning_table(result: dict) -> str:
    """The learning check of several envs per seed: one whole MSD run per row, the same env steps."""
    info = result["device"]
    cpu = info.get("cpu") or {}
    isa = [f for f in result.get("xla_flags", "").split() if "max_isa" in f]
    where = f"{info['device_kind']}" + (
        f" ({cpu.get('model', '?')}, {info.get('cpu_count')} cores{', `' + isa[0] + '`' if isa else ''})"
        if info["platform"] == "cpu" and cpu
        else ""
    )
    rows = result.get("learning", [])
    advisers = rows[0]["eval_advisers"] if rows else []
    names = [f"SSE under ({','.join(f'{g:g}' for g in a[:3])})" for a in advisers]
    lines = [
        f"Device: **{where}**, one process. Each row trains the MSD (SAC+HER future) for 52 x 1,024 env "
        "steps per seed, from the same seeds; *SSE* is the sound steady-state error of the last evaluation, "
        "mean over seeds (lower is better).",
        "",
        "| envs per seed | update-to-data | updates per seed | seeds | wall (s), compile included | compile (s) | "
        + " | ".join(names)
        + " |",
        "|---:|---:|---:|---:|---:|---:|" + "---:|" * len(names),
    ]
    for row in rows:
        updates = 52 * 1024 * row["update_to_data"]
        spread = [statistics.pstdev(col) for col in zip(*row["final_sse_by_seed"])]
        lines.append(
            f"| {row['num_envs']} | {_ratio(row['update_to_data'])} | {updates:,.0f} | {row['seeds']} | {row['wall_s']:.1f} | "
            f"{row['compile_s']:.1f} | "
            + " | ".join(f"{m:.4f} +- {sd:.4f}" for m, sd in zip(row["final_sse_mean"], spread))
            + " |"
        )
    lines += ["", "*+-*: the standard deviation over seeds."]
    return "\n".join(lines)


def update_goals_table(result: dict) -> str:
    """The update-limit goals, each met or missed by how much, with the bound that stops it."""
    brax = (result.get("brax") or {}).get("env_steps_per_s")
    ours = {row["seeds"]: row for row in result.get("ours", []) if "skipped" not in row}
    rejax = {(row["seeds"], row["buffer_size"]): row for row in valid_rejax(result)}
    floors = {row["seeds"]: row for row in result.get("floor", [])}
    ceilings, cost = result.get("ceilings"), result.get("update_cost")
    lines = ["| goal | measured | verdict |", "|---|---|---|"]

    def verdict(value, goal):
        return "met" if value >= goal else f"missed: {value / goal:.0%} of the goal"

    if brax and 1 in ours:
        x = ours[1]["env_steps_per_s_aggregate"] / brax
        lines.append(f"| one seed >= 3x Brax's 1-env rate | {x:.2f}x | {verdict(x, 3.0)} |")
    unmeasured = "not measured in this run (no rejax timing free of compiles)"
    if 1 in ours and (1, 131_072) in rejax:
        x = ours[1]["env_steps_per_s_aggregate"] / rejax[(1, 131_072)]["env_steps_per_s_aggregate"]
        lines.append(f"| one seed >= 2x rejax | {x:.2f}x | {verdict(x, 2.0)} |")
    else:
        lines.append(f"| one seed >= 2x rejax | {unmeasured} | undecided |")
    if brax and 256 in ours:
        x = ours[256]["env_steps_per_s_aggregate"] / brax
        lines.append(f"| 256 seeds >= 300x Brax | {x:.0f}x | {verdict(x, 300.0)} |")
    if 256 in ours and (256, 131_072) in rejax:
        x = ours[256]["env_steps_per_s_aggregate"] / rejax[(256, 131_072)]["env_steps_per_s_aggregate"]
        lines.append(f"| 256 seeds >= 5x rejax at its default buffer | {x:.1f}x | {verdict(x, 5.0)} |")
    else:
        lines.append(f"| 256 seeds >= 5x rejax at its default buffer | {unmeasured} | undecided |")
    if ceilings and cost and 256 in floors:
        memory = 256 * cost["bytes"] / ceilings["copy_bytes_per_s"]
        measured = 1.0 / floors[256]["updates_per_s_per_seed"]
        lines.append(
            f"| 256 seeds >= 60 % of the memory roofline (bare update) | {memory / measured:.0%} "
            f"({memory * 1e6:,.0f} us bound, {measured * 1e6:,.0f} us measured) | {verdict(memory / measured, 0.6)} |"
        )
    if ceilings and 1 in floors:
        launch = floors[1]["kernels_per_update"]["total"] * ceilings["launch"]["seconds_per_kernel"]
        measured = 1.0 / floors[1]["updates_per_s_per_seed"]
        lines.append(
            f"| (one seed's bound) launches of a bare update | {floors[1]['kernels_per_update']['total']} kernels, "
            f"{launch * 1e6:,.1f} us bound, {measured * 1e6:,.1f} us measured | the bound that stops it |"
        )
    if not any(row["cache"] == "cold" for row in result.get("sweep", [])):
        lines.append("| the paper sweep cold <= 120 s | not measured in this run | undecided |")
    for row in result.get("sweep", []):
        if row["cache"] == "cold":
            wall = row["process_wall_s"]
            said = "met" if wall <= 120 else f"missed by {wall - 120:.0f} s"
            lines.append(f"| the paper sweep cold <= 120 s | {wall:.0f} s as a process | {said} |")
    if 1 in ours:
        x = ours[1]["compile_s"]
        lines.append(
            f"| compile of one training program <= 10 s | {x:.1f} s (1 seed) | {'met' if x <= 10 else f'missed by {x - 10:.1f} s'} |"
        )
    return "\n".join(lines)


def replace_block(doc: str, name: str, body: str) -> str:
    fresh = splice(doc, f"<!-- bench:{name} -->", f"<!-- /bench:{name} -->", body)
    if fresh is None:
        raise SystemExit(f"BENCHMARKS.md has no <!-- bench:{name} --> ... <!-- /bench:{name} --> block")
    return fresh


@dataclasses.dataclass(frozen=True)
class Args:
    """Render BENCHMARKS.md's measured tables from bench.py's JSON."""

    gpu_json: Annotated[tuple[str, ...], tyro.conf.Positional] = ()
    """bench.py JSON; several (parts of one session on one machine) are merged, later keys win (none: only
    the other tables given are rewritten)."""
    merged_out: Optional[str] = None
    """Write the merged GPU JSON here (e.g. results/bench_gpu.json)."""
    cpu: Optional[str] = None
    """results/bench_cpu.json."""
    variants: tuple[str, ...] = ()
    """JSON files of A/B runs (one table)."""
    quad_step: Optional[str] = None
    """results/bench_quad_step_gpu.json (experiments/bench_quad_step.py)."""
    sharding: Optional[str] = None
    """results/bench_sharding_gpu.json (bench.py --devices 1)."""
    profile: Optional[str] = None
    """results/profile_gpu.json (experiments/profile_gpu.py): block ``profile``."""
    before: Optional[str] = None
    """bench.py JSON of the starting point before the speed changes (its own table, block ``gpu_before``)."""
    second: tuple[str, ...] = ()
    """bench.py JSON of a later lease of the same card type, merged (its sweep rows appended): blocks
    ``second_gpu``, ``second_compile`` and ``second_goals``."""
    learning: Optional[str] = None
    """bench.py JSON of the learning check (--learning-envs): block ``learning``."""
    update_limit: Optional[str] = None
    """bench.py JSON of the roofline run (--update-variants --xla-variants --num-envs, rejax): blocks
    ``roofline``, ``peers``, ``update_variants``, ``xla_variants``, ``num_envs`` and ``update_goals``."""
    fetch: Optional[str] = None
    """experiments/bench_envs.py JSON of the Fetch envs on both MJX backends on one card
    (results/fetch/gpu/bench_envs_h200.json): blocks ``fetch_backends`` and ``fetch_goals``."""
    second_out: Optional[str] = None
    """Write the merged later lease here (e.g. results/bench_gpu_lease2.json)."""
    doc: str = "BENCHMARKS.md"
    """The document whose marked blocks are rewritten."""


def _fetch_report():
    """experiments/fetch_report.py, whose Fetch tables this document shares, loaded by path."""
    import importlib.util
    import sys

    if "experiments.fetch_report" in sys.modules:
        return sys.modules["experiments.fetch_report"]
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fetch_report.py")
    spec = importlib.util.spec_from_file_location("experiments.fetch_report", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses resolve their annotations through it
    spec.loader.exec_module(module)
    return module


def merge_parts(paths, concatenate=()) -> dict:
    """bench.py JSON of several commands on one card, merged: later keys win, except the keys in
    ``concatenate`` (lists of rows), whose rows are appended; ``parts`` lists the commands."""
    gpu = {}
    for path in paths:
        part = read_json(path)
        if gpu and part["device"]["device_kind"] != gpu["device"]["device_kind"]:
            raise SystemExit(
                f"{path} was measured on {part['device']['device_kind']}, not "
                f"{gpu['device']['device_kind']}: parts of one table must share a card"
            )
        parts = gpu.get("parts", []) + (
            part.get("parts") or [" ".join(part.get("argv", []))]
        )  # a merged file keeps its list
        joined = {k: gpu.get(k, []) + part[k] for k in concatenate if part.get(k)}
        gpu.update({k: v for k, v in part.items() if v not in (None, [], {}) or k not in gpu})
        gpu.update(joined)
        gpu["parts"] = parts
    return gpu


def main(argv=None):
    args = parse_script(Args, argv, __doc__)
    gpu = merge_parts(args.gpu_json)
    if args.merged_out:
        write_json(args.merged_out, gpu)
    second = merge_parts(args.second, concatenate=("sweep",))
    if args.second_out:
        write_json(args.second_out, second)
    if not os.path.isfile(args.doc):
        script_error(f"--doc {args.doc!r} is not a file: pass the document whose marked blocks are rewritten")
    with open(args.doc) as f:
        doc = f.read()
    if gpu:
        doc = replace_block(doc, "gpu", gpu_table(gpu))
    for name, render, key in (
        ("changes", changes_table, "changes"),
        ("precision", precision_table, "precision"),
        ("compile", sweep_table, "grid_cache"),
        ("goals", goals_table, "brax"),
        ("bounds", bounds_text, "floor"),
    ):
        if gpu.get(key):
            doc = replace_block(doc, name, render(gpu))
    if args.cpu:
        doc = replace_block(doc, "cpu", cpu_table(read_json(args.cpu)))
    if args.variants:
        runs = [read_json(path) for path in args.variants]
        doc = replace_block(doc, "variants", variants_table(runs))
    if args.quad_step:
        doc = replace_block(doc, "quad", quad_step_table(read_json(args.quad_step)))
    if args.sharding:
        doc = replace_block(doc, "sharding", sharding_table(read_json(args.sharding)))
    profile = read_json(args.profile) if args.profile else None
    if profile:
        doc = replace_block(doc, "profile", profile_table(profile))
    if gpu.get("changes"):
        doc = replace_block(doc, "adopted", adopted_text(gpu, profile))
    if args.before:
        doc = replace_block(doc, "gpu_before", gpu_table(read_json(args.before)))
    if second:
        doc = replace_block(doc, "second_gpu", gpu_table(second))
        doc = replace_block(doc, "second_compile", sweep_table(second))
        doc = replace_block(doc, "second_goals", lease_goals_table(second))
        doc = replace_block(doc, "second_modes", modes_text(second))
    if args.learning:
        doc = replace_block(doc, "learning", learning_table(read_json(args.learning)))
    if args.update_limit:
        run = read_json(args.update_limit)
        for name, render, key in (
            ("roofline", roofline_table, "ceilings"),
            ("peers", peers_table, "brax"),
            ("update_variants", update_variants_table, "update_variants"),
            ("xla_variants", xla_variants_table, "xla_variants"),
            ("num_envs", num_envs_table, "num_envs"),
            ("update_goals", update_goals_table, "ours"),
        ):
            if run.get(key):
                doc = replace_block(doc, name, render(run))
    if args.fetch:
        fetch = _fetch_report()
        bench = read_json(args.fetch)
        doc = replace_block(doc, "fetch_backends", "\n".join(fetch.backends_table(bench)))
        doc = replace_block(doc, "fetch_goals", "\n".join(fetch.backend_goals(bench)))
    write_text(args.doc, doc)
    print(f"updated {args.doc}")


if __name__ == "__main__":
    try:
        main()
    except BadInput as err:  # a missing or damaged input JSON: one line, exit 2, the document untouched
        script_error(str(err))
