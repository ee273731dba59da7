"""A CPU-sized FetchReach run (marked ``fetch``: minutes; make test-fetch): SAC+HER on the MJX env
reaches the goal in at least 90 % of the evaluation episodes after 4,000 steps."""

import json
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.fetch]
pytest.importorskip("gymnasium_robotics")

# the settings docs/tutorials/fetch.md gives: HER future with k = 4, batch 256, Adam at 1e-3, gamma 0.95
FETCH_REACH_CPU = (
    "--env fetch_reach --total-steps 4000 --eval-interval 1000 --learning-starts 1000 --her future --her-k 4 "
    "--batch-size 256 --q-lr 0.001 --actor-lr 0.001 --gamma 0.95 --eval-horizon 50 --steady-state-window 10"
).split()


def test_sac_her_reaches_90_percent_success_on_fetch_reach_in_4000_steps(tmp_path):
    out = tmp_path / "reach"
    env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " --xla_cpu_use_fusion_emitters=false").strip())
    cli = [sys.executable, "-m", "aac_jax.cli", "train", *FETCH_REACH_CPU, "--out", str(out), "--no-progress"]
    proc = subprocess.run(cli, env=env, capture_output=True, text=True, timeout=1500)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = {row["adviser"]: row for row in json.loads((out / "summary.json").read_text())["summary"]}
    assert rows["none (1,0,0)"]["success_rate"]["mean"] >= 0.9
