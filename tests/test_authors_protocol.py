"""experiments/authors_protocol.py: the authors' grid per task, and its summary statistics."""

import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_the_grid_is_theirs_with_no_adviser_first(experiment):
    protocol = experiment("authors_protocol")
    fetch, hand = protocol.advisers_of("FetchPush-v4"), protocol.advisers_of("HandManipulateBlockRotateXYZ-v1")
    assert len(fetch) == len(hand) == 10 and fetch[0] == "antiwindup:1,0,0.1" and hand[0] == "pose:1,0,0.1/1,0,0.1"
    assert "antiwindup:1,0.5,0.2" in fetch and "pose:1,0,0.1/1,1,0.3" in hand  # kp = 1, position left alone


def test_the_summary_pairs_episodes_against_no_adviser(experiment):
    protocol = experiment("authors_protocol")
    task = "FetchReach-v4"
    specs = protocol.advisers_of(task)
    rows = [
        {"task": task, "adviser": s, "episode": i, "final_distance": d, "last_window_distance": d, "success": d < 0.05}
        for s, scale in ((specs[0], 1.0), (specs[1], 0.5))
        for i, d in enumerate(np.array([0.02, 0.04, 0.06, 0.08]) * scale)
    ]
    rows += [dict(r, adviser=s) for s in specs[2:] for r in rows if r["adviser"] == specs[0]]
    summary = protocol.summarise(rows, [task])[task]
    assert "final_reduction" not in summary[specs[0]]
    assert abs(summary[specs[1]]["final_reduction"]["point"] - 0.5) < 1e-12  # every episode halved
    assert summary[specs[1]]["success"]["point"] == 1.0 and summary[specs[0]]["success"]["point"] == 0.5
