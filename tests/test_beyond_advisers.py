"""experiments/beyond_advisers.py refuses a "held-out" sweep that shares seeds with the tuning one."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_held_out_actors_must_come_from_other_seeds(smoke_run, tmp_path):
    out_dir, _ = smoke_run
    proc = subprocess.run(
        [
            sys.executable,
            os.path.join(ROOT, "experiments", "beyond_advisers.py"),
            "--runs",
            str(out_dir),
            "--validate-runs",
            str(out_dir),
            "--out",
            str(tmp_path / "out"),
            "--readme",
            "",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 1 and "shares seeds [1, 2]" in proc.stderr and "not held out" in proc.stderr
    assert not (tmp_path / "out").exists()  # refused before any work or output
