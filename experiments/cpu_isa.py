"""`make demo`'s run under each x86 instruction set XLA:CPU may generate code for: the table each
prints and its wall time, on this machine.

aac-jax pins XLA:CPU to AVX2 (``aac_jax.xla.cpu_backend.ISA``), so that CPU models with wider or
narrower vector units run one program; this measures what the pin costs here (AVX2 against the
machine's own widest, ``native``) and how far a run moves when the code is built for another
instruction set, which is the spread a machine without AVX2, or a run with the pin lifted
(``AAC_JAX_CPU_ISA=native``), can show.

    python experiments/cpu_isa.py --out results/demo/isa.json
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time

from aac_jax.cli import parse_script
from aac_jax.files import write_json
from aac_jax.xla import cpu_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEMO = ["train", "--env", "mass_spring_damper", "--her", "future", "--train-adviser", "1,0,0", "--eval-adviser",
        "1,0,0", "--eval-adviser", "1.3,0.1,0.1", "--seeds", "3"]  # fmt: skip
"""make demo's arguments (the Makefile's demo target), without its --out."""


@dataclasses.dataclass(frozen=True)
class Args:
    """The demo under each instruction set, timed."""

    isas: tuple[str, ...] = ("SSE4_2", "AVX", "AVX2", "native")
    """Instruction sets (XLA's --xla_cpu_max_isa values; native: no cap, the machine's widest)."""
    out: str = "results/demo/isa.json"
    """JSON file to write."""


def run_demo(isa: str, folder: str) -> dict:
    """The demo in a fresh process with XLA:CPU built for ``isa``; its table, summary and wall time."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    if isa == "native":
        env[cpu_backend.ISA_ENV] = "native"
    else:
        env["XLA_FLAGS"] = f"--xla_cpu_max_isa={isa}"
    out = os.path.join(folder, isa)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "aac_jax.cli", *DEMO, "--out", out, "--no-progress", "--no-compile-cache"],
        capture_output=True,
        text=True,
        env=env,
    )
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"the demo under {isa} failed:\n{done.stderr[-3000:]}")
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)["summary"]
    with open(os.path.join(out, "summary.txt")) as f:
        table = f.read()
    return {"isa": isa, "process_wall_s": wall, "table": table, "summary": summary}


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    rows = []
    with tempfile.TemporaryDirectory(prefix="aac-jax-isa-") as folder:
        for isa in args.isas:
            rows.append(run_demo(isa, folder))
            print(f"{isa}: {rows[-1]['process_wall_s']:.0f} s\n{rows[-1]['table']}", flush=True)
    write_json(
        args.out,
        {
            "command": "python experiments/cpu_isa.py " + " ".join(argv or sys.argv[1:]),
            "pinned": cpu_backend.ISA,
            "cpu": cpu_backend.cpu_model(),
            "cpu_count": os.cpu_count(),
            "runs": rows,
        },  # fmt: skip
    )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
