"""Scaling of the sharded sweep: the same sweep on 1 device and on all devices, one command.

    bash experiments/device_run.sh experiments/multi_gpu_scaling.py --out "$OUT/scaling.json"

Runs ``aac-jax sweep SPEC --devices 1`` and ``--devices all`` (default spec: the paper's
mass-spring-damper grid with 4x the seeds, 80 runs) as separate processes, then
``experiments/bench.py --devices all`` (the unsharded driver against the sharded one), and
writes the wall times, compile times and the scaling efficiency
``(t_1 / t_N) / N`` to JSON. It runs on CPU with simulated devices too
(``XLA_FLAGS=--xla_force_host_platform_device_count=2 ... --spec experiments/smoke --no-bench``).
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import tempfile
import time

from aac_jax.cli import parse_script
from aac_jax.files import read_json, write_json


def _sweep(spec: str, devices: str, out: str) -> dict:
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "aac_jax.cli", "sweep", spec, "--out", out, "--no-progress", "--devices", devices],
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"sweep --devices {devices} failed: {proc.stderr[-3000:]}")
    envs = {}
    for env in sorted(os.listdir(out)):
        timing = os.path.join(out, env, "timing.json")
        if os.path.isfile(timing):
            envs[env] = read_json(timing)
    return {
        "devices": devices,
        "wall_s_process": wall,
        "envs": envs,
        "sweep_wall_s": sum(e["wall_s"] for e in envs.values()),
        "compile_s": sum(e["compile_s"] for e in envs.values()),
    }


@dataclasses.dataclass(frozen=True, kw_only=True)
class Args:
    """One sweep on one device and on all of them."""

    spec: str = "experiments/paper_msd_x4"
    """The sweep spec."""
    no_bench: bool = False
    """Only the two sweeps."""
    out: str
    """JSON file to write."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    import jax

    count = jax.device_count()
    if count < 2:
        raise SystemExit(f"only {count} device here: scaling needs 2 or more")
    work = tempfile.mkdtemp(prefix="scaling_")
    one = _sweep(args.spec, "1", os.path.join(work, "one"))
    print(f"1 device: {one['sweep_wall_s']:.1f} s (compile {one['compile_s']:.1f} s)", flush=True)
    every = _sweep(args.spec, "all", os.path.join(work, "all"))
    print(f"{count} devices: {every['sweep_wall_s']:.1f} s (compile {every['compile_s']:.1f} s)", flush=True)
    speedup = one["sweep_wall_s"] / every["sweep_wall_s"]
    train_one, train_all = (r["sweep_wall_s"] - r["compile_s"] for r in (one, every))
    report = {
        "device": jax.devices()[0].device_kind,
        "device_count": count,
        "jax": jax.__version__,
        "spec": args.spec,
        "one_device": one,
        "all_devices": every,
        "speedup_end_to_end": speedup,
        "efficiency_end_to_end": speedup / count,
        "efficiency_after_compile": (train_one / train_all) / count if train_all > 0 else None,
        "argv": sys.argv,
    }
    if not args.no_bench:
        bench_out = os.path.join(work, "bench.json")
        proc = subprocess.run(
            [
                sys.executable,
                os.path.join(os.path.dirname(__file__), "bench.py"),
                "--devices",
                "all",
                "--seeds",
                "256",
                "1024",
                "--chunks",
                "2",
                "--brax-steps",
                "0",
                "--no-grid",
                "--floor-seeds",
                "--out",
                bench_out,
            ],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise SystemExit(f"bench.py --devices all failed: {proc.stderr[-3000:]}")
        report["bench_sharding"] = read_json(bench_out)["sharding"]
    write_json(args.out, report, indent=1)
    print(f"speed-up {speedup:.2f}x on {count} devices, efficiency {speedup / count:.0%}; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
