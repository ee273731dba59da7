"""The paper's PID start against a bumpless one , on the three envs.

At reset the paper's PID starts its derivative filter at zero, so the first step's derivative
is e / T and the first goal shown is g_a + (Kp + Ki dt + Kd / T) e: g_a + 2.3 e at
PID(1.3, 0.1, 0.1).  ``PID(..., bumpless=True)`` starts the filter at the first error instead.
Every committed actor of the GPU rerun of the paper sweep (``results/beyond/sweeps/paper``, 20
per env) is evaluated under both on the env's fixed evaluation episodes, by the same
``aac_jax.run.reevaluate.evaluate_actors`` that ``aac-jax eval`` uses.  Writes
``results/beyond/bumpless.json`` and ``results/beyond/bumpless.md`` and prints the table::

    python experiments/bumpless.py
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time

import numpy as np

from aac_jax.cli import parse_script
from aac_jax.files import write_json
from aac_jax.xla import cpu_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNS = os.path.join(ROOT, "results", "beyond", "sweeps", "paper")
GAINS = (1.3, 0.1, 0.1, 0.1)
METRICS = ("steady_state_error", "itae", "settling_time", "final_error")


def measure(run_dir: str, bumpless: bool) -> dict:
    """Per-actor means over the evaluation episodes under PID ``GAINS`` started either way."""
    from aac_jax.advising import adviser as adviser_lib
    from aac_jax.run import checkpoint, reevaluate

    program, _, actors = checkpoint.load_actors(run_dir)
    advisers = adviser_lib.stack([adviser_lib.PID(*GAINS, bumpless=bumpless)])
    metrics = reevaluate.evaluate_actors(program, actors, advisers)  # (actors, 1 adviser, episodes)
    return {k: np.asarray(getattr(metrics, k))[:, 0].mean(-1).tolist() for k in METRICS}


@dataclasses.dataclass(frozen=True)
class Args:
    """The paper's start against the bumpless one, on committed actors."""

    runs: str = RUNS
    """A sweep folder with one actors file per env."""
    out: str = os.path.join(ROOT, "results", "beyond", "bumpless.json")
    """JSON file to write."""


def main(argv=None) -> int:
    cpu_backend.configure()
    args = parse_script(Args, argv, __doc__)
    from aac_jax.run import reevaluate

    result = {"gains": list(GAINS), "runs": os.path.relpath(args.runs, ROOT), "envs": {}}
    for run_dir in reevaluate.run_dirs(args.runs):
        env = os.path.basename(run_dir)
        start = time.perf_counter()
        paper, bumpless = measure(run_dir, False), measure(run_dir, True)
        result["envs"][env] = {"paper_start": paper, "bumpless": bumpless, "wall_s": time.perf_counter() - start}
        print(f"{env} ({time.perf_counter() - start:.0f} s):", file=sys.stderr)
    write_json(args.out, result)
    report = os.path.splitext(args.out)[0] + ".md"
    with open(report, "w") as f:
        f.write(
            "# The paper's PID start against a bumpless one\n\n"
            f"PID{tuple(GAINS)} on every actor of `{result['runs']}` (20 per env, trained on a GPU), the env's fixed "
            "evaluation episodes; mean ± std over actors of each actor's mean over the episodes. Regenerate: "
            "`python experiments/bumpless.py`.\n\n" + table(result) + "\n"
        )
    print(table(result))
    print(f"wrote {args.out} and {report}")
    return 0


def table(result: dict) -> str:
    """Markdown: per env and metric, the paper's start and the bumpless one (mean ± std over actors),
    and on how many actors the bumpless start is lower."""
    lines = [
        "| env | metric | paper start | bumpless start | bumpless lower on |",
        "|---|---|---|---|---:|",
    ]
    for env, cell in result["envs"].items():
        for k in METRICS:
            a, b = np.asarray(cell["paper_start"][k]), np.asarray(cell["bumpless"][k])
            lines.append(
                f"| {env} | {k} | {a.mean():.4g} ± {a.std():.2g} | {b.mean():.4g} ± {b.std():.2g} | "
                f"{int(np.sum(b < a))}/{len(a)} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
