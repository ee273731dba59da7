"""The realtime pass under load, run again and again: how many of N passes are green with every
core saturated (``AAC_JAX_TEST_LOAD=1``: tests/helpers.cpu_load beside every realtime flight).

    python experiments/realtime_under_load.py --passes 10 --out results/deploy/realtime_under_load.json

Each pass is ``pytest tests -m realtime`` in a fresh process. The JSON is rewritten after every
pass (atomically), so an interrupted series keeps the passes it finished; ``--append`` adds
passes to an existing file of the same commit. Per pass it records the exit status, the test
counts, the wall time and the clock figures that the load test prints (the vehicle's worst lag
behind the wall clock during its 20 s flight, and its late iterations caught up).
"""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
import time

from aac_jax.cli import parse_script
from aac_jax.files import read_json, write_json

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COUNTS = re.compile(r"(\d+) (passed|failed|errors?|skipped|deselected)")
LAG = re.compile(r"at most ([\d.]+) ms behind the wall clock during the flight.*?; (\d+) late iterations caught up")


@dataclasses.dataclass(frozen=True)
class Args:
    """Run the realtime pass under load N times and write what each pass gave."""

    passes: int = 10
    """How many passes to run; >= 1."""
    out: str = "results/deploy/realtime_under_load.json"
    """JSON file to write (rewritten after every pass)."""
    append: bool = False
    """Add the passes to --out's, which must come from the same commit."""
    timeout: float = 1500.0
    """Seconds one pass may take before it counts as failed."""


def commit() -> str:
    proc = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
    return proc.stdout.strip() or "unknown"


def dirty() -> bool:
    proc = subprocess.run(
        ["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT, capture_output=True, text=True
    )
    return bool(proc.stdout.strip())


def one_pass(timeout: float) -> dict:
    env = dict(os.environ, AAC_JAX_TEST_LOAD="1")
    cmd = [sys.executable, "-m", "pytest", "tests", "-m", "realtime", "-q", "-s"]
    start = time.monotonic()
    try:
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
        out, rc = proc.stdout, proc.returncode  # pytest's report and the tests' prints; warnings go to stderr
    except subprocess.TimeoutExpired as err:
        out, rc = err.stdout.decode() if isinstance(err.stdout, bytes) else (err.stdout or ""), None
    return summarise(out, rc, time.monotonic() - start, timeout)


def summarise(out: str, rc, wall: float, timeout: float) -> dict:
    """One pass's record from pytest's output and exit status (``rc`` None: it timed out)."""
    tail = out.strip().splitlines()[-1] if out.strip() else ""
    counts = {("error" if kind.startswith("error") else kind): int(n) for n, kind in COUNTS.findall(tail)}
    lag = LAG.search(out)
    failed = [line.split(" ", 1)[1].split(" - ")[0] for line in out.splitlines() if line.startswith("FAILED ")]
    return {
        "green": rc == 0,
        "exit_code": rc,
        "passed": counts.get("passed", 0),
        "failed": counts.get("failed", 0) + counts.get("error", 0),
        "failed_tests": failed,
        "wall_s": round(wall, 1),
        "worst_lag_offboard_ms": float(lag.group(1)) if lag else None,
        "late_iterations": int(lag.group(2)) if lag else None,
        "summary_line": tail if rc is not None else f"timed out after {timeout:.0f} s",
    }


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if args.passes < 1:
        print("error: --passes must be >= 1", file=sys.stderr)
        return 2
    head = commit()
    record = {"commit": head, "dirty": dirty(), "cpu_count": os.cpu_count(), "passes": []}
    if args.append:
        if not os.path.isfile(args.out):
            print(f"error: --append: no {args.out} to add to", file=sys.stderr)
            return 2
        record = read_json(args.out, "realtime-under-load record")
        if record.get("commit") != head:
            print(f"error: --append: {args.out} is from commit {record.get('commit')}, this is {head}", file=sys.stderr)
            return 2
    for i in range(args.passes):
        result = one_pass(args.timeout)
        record["passes"].append(result)
        green = sum(p["green"] for p in record["passes"])
        record["green"], record["of"] = green, len(record["passes"])
        write_json(args.out, record)
        print(
            f"pass {i + 1}/{args.passes}: {'green' if result['green'] else 'RED'} ({result['summary_line']}); "
            f"worst lag {result['worst_lag_offboard_ms']} ms; {green} of {len(record['passes'])} green so far",
            flush=True,
        )
    print(f"wrote {args.out}: {record['green']} of {record['of']} passes green under load")
    return 0 if record["green"] == record["of"] else 1


if __name__ == "__main__":
    sys.exit(main())
