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
    """2 seeds a set: every interval is there, every verdict is "too few seeds"; pooled (4 seeds) too."""
    a, _ = smoke_run
    smoke_b, _ = smoke_b_run
    proc = _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.load(open(tmp_path / "seed_sets.json"))
    assert r["sets"]["a"]["seeds"] == [1, 2] and r["sets"]["b"]["seeds"] == [3, 4]
    assert [c["claim"]["name"] for c in r["claims"]] == ["reduces", "halves"]  # the paper's spec's questions
    assert len(r["rows"]) == 8 and all(len(c["verdicts"]) == 2 for c in r["claims"])
    assert {a["rows_judged"] for a in r["agreement"].values()} == {6}
    for row in r["rows"]:
        for s in row["sets"].values():
            m = s["steady_state_error"]
            assert m["mean_ci"][0] <= m["mean"] <= m["mean_ci"][1]
            for c in s.get("claims", {}).values():
                assert c["verdict"]["both"] == "too few seeds"  # 2 seeds: no verdict
    # pooled: the sweep rule on both sets' seeds together, checked against the sets' own per-seed values
    assert r["pooled_seeds"] == 4
    for row in r["rows"]:
        p, sa, sb = row["pooled"], row["sets"]["a"], row["sets"]["b"]
        assert p["seeds"] == sa["seeds"] + sb["seeds"]
        both = sa["steady_state_error"]["per_seed"] + sb["steady_state_error"]["per_seed"]
        assert p["steady_state_error"]["per_seed"] == pytest.approx(both, rel=1e-12)
        assert p["steady_state_error"]["mean"] == pytest.approx(sum(both) / 4, rel=1e-12)
    for c in r["claims"]:
        assert all(v["pooled"]["verdict"] == "too few seeds" and v["baseline_verdict"] is None for v in c["verdicts"])
    text = open(tmp_path / "RESULTS.md").read()
    assert "set a: verdict" in text and "(the paper's claim)" in text and "(this project's stricter test)" in text
    assert text.index("## Each set alone") < text.index("## Both sets pooled")  # the planned analysis leads
    assert "planned before the runs" in text.split("## Both sets pooled")[1].splitlines()[0]  # these runs are newer
    assert _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--out", str(tmp_path), "--check").returncode == 0
    # a smaller sweep of the spec beside them: its verdicts are quoted claim by claim
    base = tmp_path / "base"
    proc = _report("--set", f"a={a}", "--set", f"b={smoke_b}", "--baseline", str(a), "--out", str(base))
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.load(open(base / "seed_sets.json"))
    for c in r["claims"]:
        assert all(v["baseline_verdict"] == v["sets"]["a"]["verdict"] for v in c["verdicts"])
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
    text = open(os.path.join(folder, "RESULTS.md")).read()
    assert "planned before the runs" in text.split("## Each set alone")[1].splitlines()[0]
    assert "**added after the runs**" in text.split("## Both sets pooled")[1].splitlines()[0]  # ce54d6e, 50 min later
    # under the stricter test, the pooled quadcopter SAC+HER strategy quoted is picked under only 89 of
    # the 200 other bootstrap seeds: marked as the minority pick, with the one picked instead
    halves = next(
        c for c in json.load(open(os.path.join(folder, "seed_sets.json")))["claims"] if c["claim"]["name"] == "halves"
    )
    quad = next(v["pooled"] for v in halves["verdicts"] if v["key"] == ["quadcopter", "SAC+HER"])
    assert round(quad["pick_rate"] * 200) == 111 and quad["pick_other"].startswith("train + evaluate adviser")
    assert "is quoted instead under 111 of 200 other bootstrap seeds; the strategy quoted is the minority pick" in text


@pytest.mark.parametrize("sweep", ["paper32/paper32_b", "paper"])
def test_no_verdict_printed_without_borderline_moves_with_the_bootstrap_seed(sweep, monkeypatch):
    """The committed verdicts under other bootstrap seeds: every strategy and claim verdict not marked
    borderline (flip rate 0) is the same under each; the borderline ones may move, and say so."""
    from aac_jax.reports import stats
    from aac_jax.run.sweep import report as sweep_report
    from aac_jax.run.sweep import verdicts as sweep_verdicts

    directory = os.path.join(ROOT, "results", *sweep.split("/"))
    committed = json.load(open(os.path.join(directory, "results.json")))
    spec, cells, arrays, _ = sweep_report.load(directory)
    stable_rows = {
        (r["env"], r["algorithm"], r["strategy"], name): c["verdict"]["both"]
        for r in committed["rows"]
        if "claims" in r
        for name, c in r["claims"].items()
        if c["flip_rate"] == 0
    }
    stable_claims = {
        (c["claim"], c["env"], c["algorithm"]): c["verdict"] for c in committed["claims"] if c["flip_rate"] == 0
    }
    assert stable_rows and stable_claims
    for seed in (7, 31337):
        monkeypatch.setattr(stats, "SEED", seed)
        monkeypatch.setattr(stats, "RESEEDS", 0)  # only the verdicts themselves, under this seed
        rows = sweep_verdicts.table(spec, cells, arrays, spec.final_evaluations)
        moved = [
            key for key in stable_rows
            for r in rows
            if (r["env"], r["algorithm"], r["strategy"]) == key[:3] and r["claims"][key[3]]["verdict"]["both"] != stable_rows[key]
        ]  # fmt: skip
        assert not moved, (seed, moved)
        claims = {(c["claim"], c["env"], c["algorithm"]): c["verdict"] for c in sweep_verdicts.all_claims(rows, spec)}
        assert all(claims[k] == v for k, v in stable_claims.items()), seed


def test_wall_times_are_compared_only_on_one_card():
    """The audit's finding: the 32-seed sets (an H200) were quoted as 1.4x a 5-seed sweep's H100 time. A
    ratio of the two is given only where every set ran on the baseline's card."""
    from helpers import load_experiment

    report = load_experiment("seed_sets_report")
    base = {"sets": {"a": {"dir": "A", "seeds": [1]}, "b": {"dir": "B", "seeds": [2]}}, "claims": [], "scope": ""}
    base |= {"wall_s": {"a": 100.0, "b": 50.0}, "spec": "s"}
    baseline = {"seeds": 5, "dir": "C", "wall_s": 200.0, "device": "H100"}
    same = report._header({**base, "devices": {"a": "H100", "b": "H100"}, "baseline": baseline})[1]
    other = report._header({**base, "devices": {"a": "H200", "b": "H200"}, "baseline": baseline})[1]
    assert "together 150 s, 0.8x the 5-seed sweep" in same
    assert "x the 5-seed sweep" not in other and "another card, so the two times are not compared" in other
