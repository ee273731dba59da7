"""Render the measured tables of BENCHMARKS.md from the JSON that experiments/bench.py wrote.

The tables sit between ``<!-- bench:NAME -->`` and ``<!-- /bench:NAME -->`` markers; the
prose around them is kept.  Nothing in a table is typed by hand.

    python experiments/bench_report.py results/bench_gpu.json --cpu results/bench_cpu.json --doc BENCHMARKS.md
"""
from __future__ import annotations

import argparse
import json
import re

AUTHORS_STEPS_PER_S = 188.0


def gpu_table(result: dict) -> str:
    device = result["device"]
    brax = result.get("brax") or {}
    brax_rate = brax.get("env_steps_per_s")
    lines = [f"Device: **{device['device_kind']}**, jax {device['jax']}. Command: `{' '.join(result.get('argv', []))}`.",
             ""]
    if brax_rate:
        lines += [f"Brax 0.14.2 SAC (`brax.training.agents.sac`), 1 env, UTD 1, batch 64, same env and widths: "
                  f"**{brax_rate:,.0f} env steps/s = updates/s** (steady state, {brax['num_timesteps']:,} steps, "
                  f"{brax['wall_s']:.1f} s in all, compile included).", ""]
    lines += ["| seeds | buffer per seed | compile (s) | chunk (s) | env steps/s per seed | updates/s aggregate "
              "| vs Brax 1 env | peak device memory (GiB) |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in result["ours"]:
        if "skipped" in row:
            lines.append(f"| {row['seeds']} | skipped: {row['skipped']} | | | | | | |")
            continue
        chunk = sorted(row["chunk_s"])[len(row["chunk_s"]) // 2]
        ratio = f"{row['updates_per_s_aggregate'] / brax_rate:,.1f}x" if brax_rate else "n/a"
        buffer = f"{row['buffer_size_per_seed']:,}" + (" (reduced to fit)" if row["buffer_reduced"] else "")
        peak = row.get("peak_bytes_in_use")
        peak_s = f"{peak / 2**30:.2f}" if peak else "n/a"
        lines.append(f"| {row['seeds']:,} | {buffer} | {row['compile_s']:.1f} | {chunk:.3f} | "
                     f"{row['env_steps_per_s_per_seed']:,.0f} | {row['updates_per_s_aggregate']:,.0f} | {ratio} | "
                     f"{peak_s} |")
    lines += ["", "Each chunk: 1,000 env steps + 1,000 SAC+HER updates per seed + an evaluation of 3 advisers x "
              "3 goals x 1,000 steps; timed chunks are the last of the 52-chunk schedule."]
    if result.get("floor"):
        lines += ["", "| seeds | bare learner update alone: updates/s per seed | aggregate |", "|---:|---:|---:|"]
        for row in result["floor"]:
            lines.append(f"| {row['seeds']:,} | {row['updates_per_s_per_seed']:,.0f} | "
                         f"{row['updates_per_s_aggregate']:,.0f} |")
    grid = result.get("grid")
    if grid:
        lines += ["", f"The paper's mass-spring-damper grid ({grid['runs']}, {grid['cells']} runs, "
                      f"{grid['episodes']} episodes, 3 evaluation advisers after every episode), end to end as a user "
                      f"runs it: **{grid['wall_s_end_to_end']:.1f} s**, of which {grid['compile_s']:.1f} s is "
                      f"building and compiling."]
    return "\n".join(lines)


def cpu_table(result: dict) -> str:
    lines = [f"Device: {result['device']} ({result['cpu_count']} cores), jax {result['jax_version']}.", "",
             "| seeds | compile (s) | env steps/s per seed | aggregate | vs the authors' 188/s |",
             "|---:|---:|---:|---:|---:|"]
    for row in result["runs"]:
        lines.append(f"| {row['seeds']} | {row['compile_s']:.1f} | {row['env_steps_per_s_per_seed']:,.0f} | "
                     f"{row['env_steps_per_s_aggregate']:,.0f} | {row['env_steps_per_s_aggregate'] / AUTHORS_STEPS_PER_S:.1f}x |")
    return "\n".join(lines)


def variants_table(results: list) -> str:
    """One row per (run, seed count): A/B runs of XLA flags and scan unrolling, all from one command."""
    lines = [f"Device: **{results[0]['device']['device_kind']}**, jax {results[0]['device']['jax']}; all rows from one "
             "device command, one process per row group.", "",
             "| variant | XLA_FLAGS (GPU part) | scan unroll | seeds | compile (s) | env steps/s per seed "
             "| updates/s aggregate | fusions + library calls in the chunk program |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for result in results:
        gpu_flags = " ".join(f for f in result.get("xla_flags", "").split() if "xla_gpu" in f) or "(none)"
        for row in result["ours"]:
            hlo = row.get("hlo", {})
            lines.append(f"| {result.get('tag') or 'default'} | `{gpu_flags}` | {row.get('scan_unroll', 1)} | "
                         f"{row['seeds']} | {row['compile_s']:.1f} | {row['env_steps_per_s_per_seed']:,.0f} | "
                         f"{row['updates_per_s_aggregate']:,.0f} | {hlo.get('fusions', 0)} + {hlo.get('custom_calls', 0)} |")
        grid = result.get("grid")
        if grid:
            lines.append(f"| {result.get('tag')}: paper grid | `{gpu_flags}` | 1 | {grid['cells']} | {grid['compile_s']:.1f} "
                         f"| end to end {grid['wall_s_end_to_end']:.1f} s | | |")
    return "\n".join(lines)


def quad_step_table(result: dict) -> str:
    lines = [f"Device: **{result['device']}**, jax {result['jax_version']} "
             "(`experiments/bench_quad_step.py`: a jitted rollout of random actions).", "",
             "| rigid body | quadcopters (vmapped) | ms per control step (50 internal steps) | compile (s) |",
             "|---|---:|---:|---:|"]
    for row in result["rows"]:
        lines.append(f"| {row['rigid_body']} | {row['batch']} | {row['ms_per_control_step']:.3f} | {row['compile_s']:.1f} |")
    return "\n".join(lines)


def sharding_table(result: dict) -> str:
    """The same driver unsharded and sharded over one device, pairwise (experiments/bench.py --devices 1)."""
    lines = [f"Device: **{result['device']['device_kind']}**, jax {result['device']['jax']}; one command "
             f"(`python {' '.join(result['argv'])}`).", "",
             "| seeds | path | compile (s) | env steps/s per seed | change vs unsharded |", "|---:|---|---:|---:|---:|"]
    base = {}
    for row in result["sharding"]:
        rate = row["env_steps_per_s_per_seed"]
        if row["path"].endswith("unsharded"):
            base[row["seeds"]] = rate
            change = ""
        else:
            change = f"{100 * (rate / base[row['seeds']] - 1):+.1f}%"
        lines.append(f"| {row['seeds']} | {row['path']} | {row['compile_s']:.1f} | {rate:,.0f} | {change} |")
    return "\n".join(lines)


def replace_block(doc: str, name: str, body: str) -> str:
    pattern = re.compile(rf"(<!-- bench:{name} -->\n)(?:.*?\n)?(<!-- /bench:{name} -->)", re.S)
    if not pattern.search(doc):
        raise SystemExit(f"BENCHMARKS.md has no <!-- bench:{name} --> ... <!-- /bench:{name} --> block")
    return pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), doc)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("gpu_json")
    parser.add_argument("--cpu", help="results/bench_cpu.json")
    parser.add_argument("--variants", nargs="*", default=[], help="JSON files of A/B runs (one table)")
    parser.add_argument("--quad-step", help="results/bench_quad_step_gpu.json (experiments/bench_quad_step.py)")
    parser.add_argument("--sharding", help="results/bench_sharding_gpu.json (bench.py --devices 1)")
    parser.add_argument("--doc", default="BENCHMARKS.md")
    args = parser.parse_args(argv)
    with open(args.gpu_json) as f:
        gpu = json.load(f)
    with open(args.doc) as f:
        doc = f.read()
    doc = replace_block(doc, "gpu", gpu_table(gpu))
    if args.cpu:
        with open(args.cpu) as f:
            doc = replace_block(doc, "cpu", cpu_table(json.load(f)))
    if args.variants:
        runs = []
        for path in args.variants:
            with open(path) as f:
                runs.append(json.load(f))
        doc = replace_block(doc, "variants", variants_table(runs))
    if args.quad_step:
        with open(args.quad_step) as f:
            doc = replace_block(doc, "quad", quad_step_table(json.load(f)))
    if args.sharding:
        with open(args.sharding) as f:
            doc = replace_block(doc, "sharding", sharding_table(json.load(f)))
    with open(args.doc, "w") as f:
        f.write(doc)
    print(f"updated {args.doc}")


if __name__ == "__main__":
    main()
