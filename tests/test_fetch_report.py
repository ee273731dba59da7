"""results/fetch/FETCH.md is what the committed Fetch results give, and it says when actors did not learn."""

import json
import os
import shutil

from helpers import assert_page_current, load_experiment

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_page_regenerates_from_the_committed_results():
    assert_page_current("fetch_report", "FETCH.md")


def _report():
    return load_experiment("fetch_report")


def test_a_sweep_whose_baseline_did_not_learn_is_said_to_say_nothing(tmp_path):
    report = _report()
    sweep = tmp_path / "sweep"
    shutil.copytree(os.path.join(ROOT, "results", "fetch", "reach_cpu"), sweep)
    results = json.loads((sweep / "results.json").read_text())
    baseline = next(r for r in results["rows"] if "verdict" not in r)
    for success, learnt in ((report.LEARNT + 0.1, True), (report.LEARNT - 0.1, False)):
        baseline["success_rate"]["mean"] = success
        (sweep / "results.json").write_text(json.dumps(results))
        text = "\n".join(report.sweep_section(str(sweep)))
        assert ("have not learnt the task" in text) is not learnt
        assert ("**too few seeds** for a verdict (2; a verdict needs 5)" in text) is learnt  # 2 seeds: no verdict
        assert f"| {success:.0%} |" in text


def test_the_two_seed_cpu_sweeps_give_no_verdict():
    """results/fetch/*_cpu: 2 seeds each, so every strategy and claim is "too few seeds", nowhere held or not."""
    for name in ("reach_cpu", "push_cpu"):
        folder = os.path.join(ROOT, "results", "fetch", name)
        results = json.load(open(os.path.join(folder, "results.json")))
        assert results["claims"] and all(c["verdict"] == "too few seeds" for c in results["claims"])
        text = open(os.path.join(folder, "RESULTS.md")).read()
        assert "no verdict, too few seeds** (2; a verdict needs 5)" in text
        claim_lines = [line for line in text.splitlines() if line.startswith("- **")]
        assert claim_lines and all("no verdict, too few seeds" in line for line in claim_lines)


def test_the_advisers_evaluated_after_a_sweep_are_paired_with_the_same_weights_without_one(tmp_path):
    """eval_advisers.json's rows against the sweep's last evaluation of the same runs without an
    adviser: errors halved on every seed read as a +50 % reduction with no spread."""
    report = _report()
    sweep = tmp_path / "push_gpu"
    shutil.copytree(os.path.join(ROOT, "results", "fetch", "push_gpu"), sweep)
    rows = json.loads((sweep / "results.json").read_text())["rows"]
    evaluated = json.loads((sweep / "eval_advisers.json").read_text())
    for r in evaluated["rows"]:
        trained = r["runs"].split(", train ", 1)[1]
        base = next(
            x for x in rows if x["strategy"].startswith(("no adviser", "train adviser")) and trained in x["strategy"]
        )
        r["steady_state_error"]["per_run"] = [0.5 * v for v in base["steady_state_error_snapshot"]["per_seed"]]
    (sweep / "eval_advisers.json").write_text(json.dumps(evaluated))
    lines = [line for line in report.antiwindup_lines(str(sweep)) if line.startswith("| ") and "antiwindup(" in line]
    assert len(lines) == 12 and all(line.endswith("| +50% [+50%, +50%] |") for line in lines)
