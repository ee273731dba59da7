"""experiments/pretrained_sound.py: the verdict rule, and the committed table and intervals as
they follow from the committed episodes (results/pretrained/sound_protocol.json)."""

import json
import os

import pytest

from aac_jax.outside import pretrained, summaries

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(ROOT, "results", "pretrained")


def test_the_verdict_has_three_values(experiment):
    verdict = experiment("pretrained_sound").verdict
    assert verdict({"low": 0.01, "high": 0.5}) == "held"
    assert verdict({"low": -0.5, "high": -0.01}) == "did not hold"
    assert verdict({"low": -0.1, "high": 0.3}) == "inconclusive"


@pytest.fixture(scope="module")
def report():
    with open(os.path.join(RESULTS, "sound_protocol.json")) as f:
        return json.load(f)


def test_the_committed_table_is_what_the_committed_reports_give(report, experiment):
    with open(os.path.join(RESULTS, "authors_protocol.json")) as f:
        authors = json.load(f)
    with open(os.path.join(RESULTS, "SOUND_PROTOCOL.md")) as f:
        text = f.read()
    assert text == experiment("pretrained_sound").markdown(report, authors)
    assert f"`{report['command']}`" in text and f"`{authors['command']}`" in text  # both protocols, with their commands
    # the three side by side, per task: theirs, theirs with the sound adviser, the sound protocol
    assert "| task | their protocol, their adviser: pick, reduction | their protocol, sound adviser:" in text
    assert "| HandManipulateBlockRotateParallel-v1 | sound adviser |" in text


def test_the_committed_intervals_follow_from_the_committed_episodes(report, experiment):
    sound = experiment("pretrained_sound")
    assert len(report["results"]) == 8  # 4 tasks x (the trained horizon, 5x it)
    for r in report["results"]:
        tuning = [pretrained.Episode(**e) for e in r["episodes"]["tuning"]]
        validation = [pretrained.Episode(**e) for e in r["episodes"]["validation"]]
        assert {e.seed for e in tuning}.isdisjoint({e.seed for e in validation})  # held out
        assert all(e.steps == r["horizon"] for e in tuning + validation)
        baseline = validation[0].adviser
        assert [s._asdict() for s in summaries.summarise(validation, baseline)] == r["validation"]
        # chosen on the tuning episodes only, by the ranking against no adviser
        assert r["chosen"] == summaries.best_against_baseline(summaries.summarise(tuning, baseline))
        if r["chosen"] is not None:
            chosen = next(s for s in r["validation"] if s["adviser"] == r["chosen"])
            assert r["verdict"] == sound.verdict(chosen["steady_state_reduction"])
