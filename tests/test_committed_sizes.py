"""No new committed file over 1 MB: long per-step records and weights of new results are kept
out of git or made smaller (README, Results). The files over it from before the rule are listed,
each at most its size then, and leave the list when they are removed or shrunk."""

from __future__ import annotations

import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LIMIT = 1_000_000
"""Bytes a committed file may hold."""
BEFORE_THE_RULE = {
    "examples/authors_policies/FetchPick_pqe_sd100.pt": 1200407,
    "examples/authors_policies/FetchPush_pqe_sd100.pt": 1191447,
    "examples/authors_policies/FetchReach_pqe_sd100.pt": 1152023,
    "examples/authors_policies/HandManipulateBlockRotateParallel_pqe_sd100.pt": 1327959,
    "examples/authors_policies/HandManipulateBlockRotateXYZ_pqe_sd100.pt": 1326167,
    "results/beyond/held_out/advisers.json": 4144102,
    "results/beyond/held_out_reverse/advisers.json": 4148463,
    "results/beyond/sweeps/arm_budget/robot_arm/metrics.json": 3546388,
    "results/beyond/sweeps/paper/mass_spring_damper/actors.msgpack": 1475113,
    "results/beyond/sweeps/paper/quadcopter/actors.msgpack": 1557357,
    "results/beyond/sweeps/paper/quadcopter/metrics.json": 2229602,
    "results/beyond/sweeps/paper/robot_arm/actors.msgpack": 1516233,
    "results/beyond/sweeps/paper/robot_arm/metrics.json": 2332147,
    "results/beyond/sweeps/quad_longer/quadcopter/metrics.json": 1659730,
    "results/paper/quadcopter/metrics.json": 2232299,
    "results/paper/robot_arm/metrics.json": 2330950,
    "results/paper32/paper32_a/mass_spring_damper/actors.msgpack": 9439488,
    "results/paper32/paper32_a/mass_spring_damper/metrics.json": 6312415,
    "results/paper32/paper32_a/quadcopter/actors.msgpack": 9965824,
    "results/paper32/paper32_a/quadcopter/metrics.json": 14285547,
    "results/paper32/paper32_a/robot_arm/actors.msgpack": 9702656,
    "results/paper32/paper32_a/robot_arm/metrics.json": 14861004,
    "results/paper32/paper32_b/mass_spring_damper/actors.msgpack": 9439488,
    "results/paper32/paper32_b/mass_spring_damper/metrics.json": 6313882,
    "results/paper32/paper32_b/quadcopter/actors.msgpack": 9965824,
    "results/paper32/paper32_b/quadcopter/metrics.json": 14282115,
    "results/paper32/paper32_b/robot_arm/actors.msgpack": 9702656,
    "results/paper32/paper32_b/robot_arm/metrics.json": 14927973,
    "results/td3_msd/mass_spring_damper-sac/actors.msgpack": 1475113,
    "results/td3_msd/mass_spring_damper-td3/actors.msgpack": 1474928,
}  # fmt: skip


def _tracked() -> list[str]:
    if not os.path.isdir(os.path.join(ROOT, ".git")):
        pytest.skip("not a git checkout (an installed copy): no committed files to check")
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True, timeout=60).stdout
    return [p for p in listed.decode().split("\0") if p and os.path.isfile(os.path.join(ROOT, p))]


def over_the_limit(paths, size=lambda p: os.path.getsize(os.path.join(ROOT, p)), before=BEFORE_THE_RULE) -> dict:
    """Each path over LIMIT bytes that is not listed from before the rule, or has grown since."""
    return {p: size(p) for p in paths if size(p) > LIMIT and size(p) > before.get(p, LIMIT)}


def test_no_committed_file_is_over_the_limit_but_those_from_before_it():
    assert not over_the_limit(_tracked())


def test_the_listed_files_are_still_over_it_or_leave_the_list():
    tracked = set(_tracked())
    gone = [p for p in BEFORE_THE_RULE if p not in tracked or os.path.getsize(os.path.join(ROOT, p)) <= LIMIT]
    assert not gone, f"no longer over {LIMIT:,} bytes or not committed: take them off BEFORE_THE_RULE: {gone}"


def test_the_check_sees_a_new_large_file_and_a_grown_old_one():
    sizes = {"new.json": LIMIT + 1, "old.json": 2 * LIMIT, "small.json": 10}
    found = over_the_limit(sizes, size=sizes.get, before={"old.json": 2 * LIMIT - 1})
    assert found == {"new.json": LIMIT + 1, "old.json": 2 * LIMIT}
