"""experiments/beyond_advisers.py refuses a "held-out" sweep that shares seeds with the tuning one."""

import argparse
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_held_out_actors_must_come_from_other_seeds(smoke_run, experiment):
    beyond_advisers = experiment("beyond_advisers")
    env_dir = str(smoke_run[0] / "mass_spring_damper")
    with pytest.raises(SystemExit, match=r"shares seeds \[1, 2\] with .*: not held out"):
        beyond_advisers.compare_env(env_dir, argparse.Namespace(), validate_dir=env_dir)  # before any work
