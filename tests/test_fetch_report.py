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
        assert (f"**{results['claims'][0]['verdict']}**" in text) is learnt
        assert f"| {success:.0%} |" in text
