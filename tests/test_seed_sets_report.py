"""experiments/seed_sets_report.py on the CI sweep run on two disjoint seed sets (smoke, smoke_b):
the pipeline the 32-seed GPU sweeps go through, with real sweeps."""

import json
import os
import shutil

import pytest
from helpers import experiment_main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _report(*args):
    return experiment_main("seed_sets_report", *args)


def test_two_seed_sets_side_by_side_with_intervals_verdicts_and_agreement(smoke_run, smoke_b_run, tmp_path):
    a, _ = smoke_run
    smoke_b, _ = smoke_b_run
    proc = _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.load(open(tmp_path / "seed_sets.json"))
    assert r["sets"]["a"]["seeds"] == [1, 2] and r["sets"]["b"]["seeds"] == [3, 4]
    assert len(r["rows"]) == 8 and len(r["claims"]) == 2 and r["rows_judged"] == 6
    for row in r["rows"]:
        verdicts = set()
        for s in row["sets"].values():
            assert (
                s["steady_state_error"]["mean_ci"][0]
                <= s["steady_state_error"]["mean"]
                <= s["steady_state_error"]["mean_ci"][1]
            )
            if "verdict" in s:
                assert s["verdict"]["both"] in ("held", "did not hold", "inconclusive")
                verdicts.add(s["verdict"]["both"])
        if verdicts:
            assert row["agree"] == (len(verdicts) == 1)
    assert r["rows_agree"] == sum(row["agree"] for row in r["rows"] if "verdict" in row["sets"]["a"])
    text = open(tmp_path / "RESULTS.md").read()
    assert f"{r['claims_agree']} of 2 claims" in text and "set a: verdict" in text and "set b: verdict" in text
    assert _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--out", str(tmp_path), "--check").returncode == 0


def test_sets_that_share_seeds_or_differ_in_spec_are_refused(smoke_run, smoke_b_run, tmp_path):
    a, _ = smoke_run
    smoke_b, _ = smoke_b_run
    proc = _report("--set", f"a={a}", "--set", f"b={a}", "--out", str(tmp_path / "x"))
    assert proc.returncode == 2 and "share seeds [1, 2]" in proc.stderr and not (tmp_path / "x").exists()
    changed = tmp_path / "changed"
    shutil.copytree(smoke_b, changed)
    config = json.load(open(changed / "config.json"))
    config["spec"]["her"] = ["none"]
    json.dump(config, open(changed / "config.json", "w"))
    proc = _report("--set", f"a={a}", "--set", f"b={changed}", "--out", str(tmp_path / "y"))
    assert proc.returncode == 2 and "is not the spec of set a on other seeds" in proc.stderr


def test_the_committed_32_seed_results_regenerate_from_their_metrics():
    """results/paper32/RESULTS.md is what the committed sweeps of both seed sets give."""
    folder = os.path.join(ROOT, "results", "paper32")
    if not os.path.isfile(os.path.join(folder, "RESULTS.md")):
        pytest.skip("results/paper32 is made on a GPU (experiments/device_sweep.sh); not committed yet")
    sets = ["--set", f"a={folder}/paper32_a", "--set", f"b={folder}/paper32_b"]
    proc = _report(
        *sets, "--baseline", os.path.join(ROOT, "results", "beyond", "sweeps", "paper"), "--out", folder, "--check"
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
