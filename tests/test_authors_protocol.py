"""experiments/authors_protocol.py: the authors' grid per task, and its summary statistics."""

import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


HAND = "HandManipulateBlockRotateParallel-v1"


def test_the_grid_is_theirs_with_no_adviser_first_and_their_hand_task(experiment):
    protocol = experiment("authors_protocol")
    assert HAND in protocol.TASKS and not any("XYZ" in t for t in protocol.TASKS)  # the task their README evaluates
    fetch, theirs = protocol.advisers_of("FetchPush-v4"), protocol.advisers_of(HAND, protocol.THEIRS)
    sound = protocol.advisers_of(HAND, protocol.SOUND)
    assert len(fetch) == len(theirs) == len(sound) == 10 and fetch[0] == "antiwindup:1,0,0.1"
    assert theirs[0] == "authors_pose:1,0,0.1/1,0,0.1" and sound[0] == "pose:1,0,0.1/1,0,0.1"
    assert "antiwindup:1,0.5,0.2" in fetch and "authors_pose:1,0,0.1/1,1,0.3" in theirs  # kp = 1, position left alone
    assert protocol.arms_of("FetchPush-v4") == (protocol.THEIRS,) and protocol.arms_of(HAND) == (
        protocol.THEIRS,
        protocol.SOUND,
    )


def test_the_summary_pairs_episodes_against_no_adviser(experiment):
    protocol = experiment("authors_protocol")
    task = "FetchReach-v4"
    specs = protocol.advisers_of(task)
    rows = [
        {"task": task, "arm": protocol.THEIRS, "adviser": s, "episode": i, "final_distance": d,
         "distance_after_last_step": d, "last_window_distance": d, "success": d < 0.05}
        for s, scale in ((specs[0], 1.0), (specs[1], 0.5))
        for i, d in enumerate(np.array([0.02, 0.04, 0.06, 0.08]) * scale)
    ]  # fmt: skip
    rows += [dict(r, adviser=s) for s in specs[2:] for r in rows if r["adviser"] == specs[0]]
    summary = protocol.summarise(rows, [task])[f"{task} | {protocol.THEIRS}"]
    assert "final_distance_reduction" not in summary[specs[0]]
    assert abs(summary[specs[1]]["final_distance_reduction"]["point"] - 0.5) < 1e-12  # every episode halved
    assert abs(summary[specs[1]]["final_distance_median_reduction"]["point"] - 0.5) < 1e-12
    assert summary[specs[1]]["success"]["point"] == 1.0 and summary[specs[0]]["success"]["point"] == 0.5
    assert protocol.pick(summary) == specs[1]


def test_the_committed_report_is_what_its_episodes_give(experiment):
    """results/pretrained/AUTHORS_PROTOCOL.md and its summary follow from the committed episode rows,
    and the report states every way the run differs from theirs."""
    import json

    protocol = experiment("authors_protocol")
    with open(os.path.join(ROOT, "results", "pretrained", "authors_protocol.json")) as f:
        report = json.load(f)
    tasks = list(dict.fromkeys(key.split(" | ")[0] for key in report["summary"]))
    assert tasks == list(protocol.TASKS)
    assert protocol.summarise(report["rows"], tasks) == report["summary"]
    with open(os.path.join(ROOT, "results", "pretrained", "AUTHORS_PROTOCOL.md")) as f:
        text = f.read()
    assert text == protocol.markdown(report)
    assert "## How this run differs from theirs" in text and "no longer registers -v2" in text
    assert f"| {HAND} | sound adviser |" in text
