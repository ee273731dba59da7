"""experiments/fly_report.py's goals and statistics (the flights themselves: tests/test_deploy.py)."""

import os

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_goals_are_seeded_and_never_descend(experiment):
    fly_report = experiment("fly_report")
    goals = fly_report.draw_goals(10, 2026, 0.6)
    assert goals == fly_report.draw_goals(10, 2026, 0.6) != fly_report.draw_goals(10, 2027, 0.6)
    ned = np.array([[float(x) for x in g.split(",")] for g in goals])
    assert ned.shape == (10, 3) and np.all(np.abs(ned[:, :2]) <= 0.6)
    assert np.all((ned[:, 2] >= -0.5) & (ned[:, 2] <= 0.0))  # climb or level: 30 s from 3 m never lands


def test_the_summary_averages_repeats_per_goal_then_bootstraps_over_goals(experiment):
    fly_report = experiment("fly_report")
    goals = ["0,0,0", "1,0,0", "0,1,0"]
    policy, loop = "policy + adviser", fly_report.VEHICLE_LOOP
    per_goal = {policy: [0.2, 0.4, 0.3], loop: [0.1, 0.1, 0.2]}
    records = [
        {"controller": name, "goal": g, "mavlink_steady_state_error": per_goal[name][i] + d}
        for name in per_goal
        for i, g in enumerate(goals)
        for d in (-0.01, 0.01)  # two repeats, symmetric about the goal's mean
    ]
    summary = fly_report.summarise(per_goal, records, goals, {policy: np.array([0.1, 0.2, 0.3])})
    np.testing.assert_allclose(summary[policy]["per_goal"], per_goal[policy])
    assert summary[policy]["mavlink_steady_state_error"] == np.mean(per_goal[policy])
    assert abs(summary[policy]["repeat_std"] - np.std([-0.01, 0.01], ddof=1)) < 1e-12
    i = summary[policy]["interval"]
    assert min(per_goal[policy]) - 1e-12 <= i["low"] <= i["point"] <= i["high"] <= max(per_goal[policy]) + 1e-12
    ratio = summary[policy]["x_vehicle_loop"]
    assert abs(ratio["point"] - 0.3 / (0.4 / 3)) < 1e-12  # ratio of the means, paired by goal
    assert abs(summary[policy]["pure_sim_steady_state_error"] - 0.2) < 1e-12 and "x_vehicle_loop" not in summary[loop]


def test_the_committed_flights_regenerate_from_their_records(experiment):
    """FLIGHTS.md and the report's summary are what its per-flight records and pure-sim errors give."""
    fly_report = experiment("fly_report")
    out = os.path.join(ROOT, "results", "beyond", "flights", "like_for_like")
    assert fly_report.main(["--run", "unused", "--out", out, "--check"]) == 0
    report = fly_report.read_json(os.path.join(out, "flight_report.json"))
    assert len(report["goals_ned"]) >= 20  # the bar for a like-for-like comparison
    records = [dict(r) for r in report["records"]]
    records[0]["mavlink_steady_state_error"] += 0.1
    summary, _ = fly_report.regenerate({**report, "records": records})
    assert summary != report["summary"]  # the check reads the records: one flight changed changes it


def test_advisers_and_goals_are_repeatable_flags(experiment):
    fly_report = experiment("fly_report")
    from aac_jax.cli import parse_script

    args = parse_script(fly_report.Args, ["--run", "r", "--adviser", "0.5,0.05,0.1", "--adviser", "1,0,0"], "")
    assert args.adviser == ("0.5,0.05,0.1", "1,0,0") and args.goal == ()
    assert parse_script(fly_report.Args, ["--run", "r", "--goal", "0.1,0,0"], "").goal == ("0.1,0,0",)
