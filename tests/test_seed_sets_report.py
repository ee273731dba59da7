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
    # pooled: the sweep rule on both sets' seeds together, checked against the sets' own per-seed values
    assert r["pooled_seeds"] == 4
    for row in r["rows"]:
        p, sa, sb = row["pooled"], row["sets"]["a"], row["sets"]["b"]
        assert p["seeds"] == sa["seeds"] + sb["seeds"]
        both = sa["steady_state_error"]["per_seed"] + sb["steady_state_error"]["per_seed"]
        assert p["steady_state_error"]["per_seed"] == pytest.approx(both, rel=1e-12)
        assert p["steady_state_error"]["mean"] == pytest.approx(sum(both) / 4, rel=1e-12)
        if "verdict" in p:
            cut = p["reduction_interval"]
            if p["verdict"]["error"] == "held":
                assert cut["low"] > 0.5
            if p["verdict"]["both"] == "held":
                assert p["verdict"]["error"] == p["verdict"]["return"] == "held"
            if not row["agree"]:  # no vote between the sets: only the pooled interval decides
                assert p["verdict"]["both"] != "held" or cut["low"] > 0.5
    for c in r["claims"]:
        assert c["pooled"]["verdict"] in ("held", "did not hold", "inconclusive") and c["baseline_verdict"] is None
    text = open(tmp_path / "RESULTS.md").read()
    assert f"{r['claims_agree']} of 2 claims" in text and "set a: verdict" in text and "set b: verdict" in text
    assert "pooled (4 seeds): verdict" in text and "Against the paper" in text
    assert _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--out", str(tmp_path), "--check").returncode == 0
    # a smaller sweep of the spec beside them: its verdicts are quoted row by row
    base = tmp_path / "base"
    proc = _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--baseline", str(a), "--out", str(base))
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.load(open(base / "seed_sets.json"))
    for row in r["rows"]:
        assert row["baseline_verdict"] == row["sets"]["a"].get("verdict", {}).get("both", "baseline")
    for c in r["claims"]:
        assert c["baseline_verdict"] == c["sets"]["a"]["verdict"]
    assert "Against the 2-seed sweep" in open(base / "RESULTS.md").read()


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
