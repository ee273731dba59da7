"""experiments/beyond_advisers.py refuses a "held-out" sweep that shares seeds with the tuning one,
and the committed held-out comparisons (set a's gains on set b's actors and the reverse) are what
their saved figures give, intervals included."""

import argparse
import json
import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_held_out_actors_must_come_from_other_seeds(smoke_run, experiment):
    beyond_advisers = experiment("beyond_advisers")
    env_dir = str(smoke_run[0] / "mass_spring_damper")
    with pytest.raises(SystemExit, match=r"shares seeds \[1, 2\] with .*: not held out"):
        beyond_advisers.compare_env(env_dir, argparse.Namespace(), validate_dir=env_dir)  # before any work


@pytest.mark.parametrize("folder, tuned_on, quoted_on", [("held_out", "a", "b"), ("held_out_reverse", "b", "a")])
def test_the_committed_held_out_comparisons_regenerate(folder, tuned_on, quoted_on, tmp_path, experiment):
    beyond_advisers = experiment("beyond_advisers")
    committed = os.path.join(ROOT, "results", "beyond", folder)
    report = json.load(open(os.path.join(committed, "advisers.json")))
    for env in report["envs"]:
        assert env["run_dir"].startswith(f"results/paper32/paper32_{tuned_on}/")
        assert env["validated_on"].startswith(f"results/paper32/paper32_{quoted_on}/")
        assert len(env["actors"]) == len(env["tuning_actors"]) == 128
    args = ["--from-json", os.path.join(committed, "advisers.json"), "--out", str(tmp_path), "--readme", ""]
    assert beyond_advisers.main(args) == 0
    text = open(tmp_path / "ADVISERS.md").read()
    assert text == open(os.path.join(committed, "ADVISERS.md")).read()
    # the interval table's first reduction is the paired ratio of means over the held-out actors
    env = report["envs"][0]
    sse = np.asarray(env["validation"]["steady_state_error"])
    point = 1 - sse[:, 1].mean() / sse[:, 0].mean()
    assert f"| {env['env']} | paper PID: {env['labels']['paper PID']} | " in text and f"{point:+.0%} [" in text
