"""experiments/compile_time.py times each program of a spec from no persistent cache, and writes
nothing over an existing file."""

import json
import os
import sys

from helpers import run_with_deadline

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "experiments", "compile_time.py")


def test_each_program_of_the_spec_is_compiled_and_timed_without_a_cache(tmp_path):
    out = tmp_path / "compile.json"
    proc = run_with_deadline([sys.executable, SCRIPT, os.path.join(ROOT, "experiments", "smoke.toml"),
                              "--out", str(out)], timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    record = json.loads(out.read_text())
    (row,) = record["rows"]  # the smoke spec: one env, one agent
    assert record["persistent_cache"] is False and record["spec"] == "smoke"
    assert row["runs"] == 8 and row["trace_lower_compile_s"] > 0 and row["make_train_s"] > 0
    proc = run_with_deadline([sys.executable, SCRIPT, os.path.join(ROOT, "experiments", "smoke.toml"),
                              "--out", str(out)], timeout=120)  # fmt: skip
    assert proc.returncode == 2 and "exists" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert json.loads(out.read_text()) == record
    # a folder that is not there is refused before any work, not after it
    nowhere = tmp_path / "missing" / "compile.json"
    proc = run_with_deadline([sys.executable, SCRIPT, os.path.join(ROOT, "experiments", "smoke.toml"),
                              "--out", str(nowhere)], timeout=120)  # fmt: skip
    assert proc.returncode == 2 and "does not exist" in proc.stderr and not nowhere.parent.exists()
