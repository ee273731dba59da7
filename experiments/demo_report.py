"""The README's demo table and time, from a committed record of a `make demo` run.

    make demo-record                                   # runs make demo, then this script
    python experiments/demo_report.py --run runs/demo  # record a finished demo run and rewrite the README
    python experiments/demo_report.py --check          # exit 1 if the README is not what the record gives

``--run`` copies the run's ``summary.json`` and ``summary.txt`` and the command, device and
versions from its ``config.json`` into ``results/demo/``; the README's block between the
``demo`` markers is then rendered from ``results/demo/`` alone, so ``tests/test_readme.py``
can check it against the committed record.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
from typing import Optional

from aac_jax.cli import parse_script
from aac_jax.files import read_json, replace_between, write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RECORD = os.path.join(ROOT, "results", "demo")
README = os.path.join(ROOT, "README.md")
BEGIN, END = "<!-- demo:begin -->", "<!-- demo:end -->"


def record(run_dir: str, where: str = RECORD) -> None:
    """Copy what the README quotes of a finished demo run into ``where``."""
    os.makedirs(where, exist_ok=True)
    for name in ("summary.json", "summary.txt"):
        shutil.copy(os.path.join(run_dir, name), os.path.join(where, name))
    meta = read_json(os.path.join(run_dir, "config.json"))
    keep = {
        k: meta[k]
        for k in ("command", "device", "platform", "jax_version", "seeds", "wall_time_s", "compile_time_s", "cpu")
        if k in meta
    }
    write_json(os.path.join(where, "run.json"), keep)


def block(where: str = RECORD) -> str:
    """The README's demo paragraph and table, from the record alone."""
    run = read_json(os.path.join(where, "run.json"))
    with open(os.path.join(where, "summary.txt")) as f:
        table = f.read().rstrip("\n")
    cpu = f", {run['cpu']['model']} with XLA:CPU pinned to AVX2" if run.get("cpu") else ""
    return (
        f"One run on the 2-core CPU machine{cpu} ({run['wall_time_s']:.0f} s, {run['compile_time_s']:.0f} s of it "
        f"compiling; jax {run['jax_version']}; recorded in `results/demo/`) printed:\n\n```\n{table}\n```"
    )


@dataclasses.dataclass(frozen=True)
class Args:
    """Record a demo run into results/demo/ and rewrite README.md's demo block from it."""

    run: Optional[str] = None
    """A finished demo run folder to record (runs/demo)."""
    check: bool = False
    """Only check that the README matches the record."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if args.check:
        with open(README) as f:
            text = f.read()
        if f"{BEGIN}\n{block()}\n{END}" not in text:
            print("README.md's demo block is not what results/demo/ gives; run experiments/demo_report.py")
            return 1
        return 0
    if args.run:
        record(args.run)
    if not replace_between(README, BEGIN, END, block()):
        raise SystemExit(f"README.md has no {BEGIN} ... {END} block")
    print(f"rewrote the demo block of {README} from {RECORD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
