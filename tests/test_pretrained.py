"""aac_jax.outside.pretrained and the eval-policy / tune-policy commands: the vector-env evaluation
against a plain one-env loop (one and two worker processes; episodes held past ``terminated`` by
default, stopped there on request), numbers independent of the worker count, the paired summary,
the ranking against no adviser, held-out tuning, and the commands as real subprocesses."""

import json
import os

import numpy as np
import pytest

from aac_jax.advising.specs import format_spec, parse_spec
from aac_jax.errors import BadInput
from aac_jax.outside import commands as policy_commands
from aac_jax.outside import pretrained, summaries, tuning

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REACH = os.path.join(ROOT, "examples", "authors_policies", "FetchReach_pqe_sd100.pt")
GOAL_LINE = os.path.join(ROOT, "examples", "goal_line.py")
ENV = "mass_spring_damper"
ADVISERS = [pretrained.NO_ADVISER, parse_spec("1.5,0.5,0")]


def away_from_the_goal(obs):
    """A fixed policy for our env that drives each mass away from its (shown) goal, so that some
    episodes leave the failure bound and end early, at steps that depend on the seed."""
    error = np.asarray(obs["desired_goal"]) - np.asarray(obs["achieved_goal"])
    return np.clip(-3.0 * error[..., :2], -1.0, 1.0).astype(np.float32)


def plain_loop(seeds, steps, window, stop, env_id=ENV, policy=away_from_the_goal, advisers=ADVISERS):
    """One env, one episode at a time, as a user would write it: the reference. ``stop``: end the
    episode at ``terminated``; else step on and note where it first said so."""
    import gymnasium

    from aac_jax.envs import gymnasium as gym_lib

    rows = []
    for adviser in advisers:
        env = gym_lib.Advised(gym_lib.make(env_id) if env_id == ENV else gymnasium.make(env_id), adviser)
        for seed in seeds:
            obs, _ = env.reset(seed=seed)
            distances, success, first = [], False, None
            for t in range(steps):
                obs, _, terminated, _, info = env.step(policy(obs))
                distances.append(float(np.linalg.norm(obs["achieved_goal"] - env.real_goal)))
                success = info["is_success"]
                if terminated and first is None:
                    first = t + 1
                if terminated and stop:
                    break
            rows.append(
                (
                    format_spec(adviser),
                    seed,
                    distances[-1],
                    np.mean(distances[-window:]),
                    success,
                    len(distances),
                    first,
                )
            )
    return rows


@pytest.mark.parametrize("jobs, stop", [(1, False), (2, False), (1, True)])
def test_the_vector_env_gives_the_plain_loop_episodes(jobs, stop):
    reference = plain_loop([0, 1, 2], 100, 7, stop)
    rows = pretrained.evaluate(
        ENV, away_from_the_goal, ADVISERS, [0, 1, 2], 100, 7, jobs=jobs, progress=False, stop_at_terminated=stop
    )
    assert len(rows) == len(reference)  # the spare worker of the last batch adds no episode
    for row, ref in zip(rows, reference):
        assert (row.adviser, row.seed, row.success, row.steps, row.terminated_at) == (*ref[:2], *ref[4:])
        np.testing.assert_allclose([row.final_distance, row.steady_state_error], ref[2:4], rtol=1e-5, atol=1e-7)
    assert any(r.terminated_at for r in rows), "failure terminates ours: some episodes should say terminated"
    if stop:
        assert len({r.steps for r in rows}) > 1
    else:
        assert {r.steps for r in rows} == {100}
    assert rows[3].steady_state_error != rows[0].steady_state_error  # the adviser changed between the two


def test_a_steady_state_holds_the_goal_past_an_env_that_terminates_on_success():
    """The audit's PandaReach case, on a toy env of our own that ends an episode on success: stopped
    at terminated, the 'steady-state error' is the approach; held, it is the offset the policy keeps."""
    pretrained.import_modules([GOAL_LINE])
    import goal_line

    env_id, seeds, advisers = "GoalLine-v0", list(range(6)), [pretrained.NO_ADVISER]
    held = pretrained.evaluate(env_id, goal_line.biased_policy, advisers, seeds, 60, 6, progress=False)
    stopped = pretrained.evaluate(
        env_id, goal_line.biased_policy, advisers, seeds, 60, 6, progress=False, stop_at_terminated=True
    )
    reference = plain_loop(seeds, 60, 6, False, "GoalLine-v0", goal_line.biased_policy, advisers)
    for row, ref in zip(held, reference):
        assert (row.steps, row.terminated_at) == (60, ref[6])
        np.testing.assert_allclose(row.steady_state_error, ref[3], rtol=1e-6)
        np.testing.assert_allclose(row.steady_state_error, goal_line.OFFSET, rtol=1e-3)
    ended = [r for r in stopped if r.terminated_at]
    assert ended and all(r.steps == r.terminated_at < 60 for r in ended)
    assert all(
        r.final_distance < goal_line.SUCCESS_DISTANCE < goal_line.OFFSET for r in ended
    )  # the approach, not the hold
    summary = summaries.summarise(held, format_spec(pretrained.NO_ADVISER))
    line = summaries.episode_lengths(summary, 60)
    assert f"every episode ran 60 steps; in {len(ended)} of 6 episodes the env said terminated" in line
    assert "ended before 60" in summaries.episode_lengths(
        summaries.summarise(stopped, format_spec(pretrained.NO_ADVISER)), 60
    )


def test_the_policy_sees_one_observation_at_a_time_so_the_worker_count_changes_no_number():
    seen = []

    def recording(obs):
        seen.append(np.shape(obs["observation"]))
        return away_from_the_goal(obs)

    one = pretrained.evaluate(ENV, recording, ADVISERS, [0, 1, 2], 30, 5, jobs=1, progress=False)
    two = pretrained.evaluate(ENV, recording, ADVISERS, [0, 1, 2], 30, 5, jobs=2, progress=False)
    assert one == two
    assert set(seen) == {(pretrained.make_env(ENV, 30).observation_space["observation"].shape[0],)}


def _episodes(adviser, values):
    return [pretrained.Episode(adviser, s, v, v, False, 10) for s, v in enumerate(values)]


def test_the_star_goes_to_the_adviser_that_surely_beats_no_adviser_or_to_none():
    base = format_spec(pretrained.NO_ADVISER)
    rng = np.random.default_rng(0)
    none = rng.uniform(0.9, 1.1, 40)
    erratic = none * np.where(np.arange(40) % 2 == 0, 0.05, 1.4)  # lower mean error, but half the episodes worse
    steady = none * 0.8  # a smaller cut, on every episode
    rows = _episodes(base, none) + _episodes("1,2,0", erratic) + _episodes("1,1,0", steady)
    table = summaries.summarise(rows, base)
    lowest = min(table[1:], key=lambda s: s.steady_state_error["point"]).adviser
    assert lowest == "1,2,0" and summaries.best_against_baseline(table) == "1,1,0"
    worse = summaries.summarise(_episodes(base, none) + _episodes("1,2,0", none * 1.2), base)
    assert summaries.best_against_baseline(worse) is None
    assert " *" not in summaries.format_summaries(worse, None)


def test_the_summary_pairs_episodes_against_no_adviser():
    base, other = format_spec(pretrained.NO_ADVISER), "antiwindup:1,2,0.5"
    rows = [pretrained.Episode(base, s, d, d, d < 0.05, 10) for s, d in enumerate([0.02, 0.04, 0.06, 0.08])]
    rows += [pretrained.Episode(other, r.seed, r.final_distance / 2, r.steady_state_error / 4, True, 10) for r in rows]
    none, advised = summaries.summarise(rows, base)
    assert none.final_reduction is None and none.success["point"] == 0.5
    assert (
        abs(advised.final_reduction["point"] - 0.5) < 1e-12
        and abs(advised.steady_state_reduction["point"] - 0.75) < 1e-12
    )
    with pytest.raises(BadInput, match="paired by episode"):
        summaries.summarise(rows + [pretrained.Episode(other, 99, 0.1, 0.1, True, 10)], base)
    assert "antiwindup(1,2,sigma=0.5)" in summaries.format_summaries([none, advised], other)


def test_tuning_chooses_on_its_own_episodes_and_quotes_the_held_out_ones():
    candidates = [
        parse_spec("antiwindup:1,0.5,0.5"),
        parse_spec("antiwindup:1,3,0.5"),
        parse_spec("antiwindup:0.5,0,0.1"),
    ]
    reference = parse_spec("antiwindup:1,1,0.5")
    tuned = tuning.tune(
        ENV, away_from_the_goal, candidates, [0, 1], [10, 11], 40, 5, references=[reference], progress=False
    )
    chosen = summaries.best_against_baseline(summaries.summarise(tuned.tuning, format_spec(pretrained.NO_ADVISER)))
    assert tuned.chosen == chosen
    quoted = [format_spec(pretrained.NO_ADVISER), *([chosen] if chosen else []), format_spec(reference)]
    assert list(dict.fromkeys(r.adviser for r in tuned.validation)) == quoted
    assert {r.seed for r in tuned.tuning} == {0, 1} and {r.seed for r in tuned.validation} == {10, 11}
    with pytest.raises(BadInput, match="share seeds"):
        tuning.tune(ENV, away_from_the_goal, candidates, [0, 1], [1, 2], 40, 5, progress=False)


def test_the_authors_grid_and_bad_input():
    assert (
        len(pretrained.authors_grid("FetchPush-v4")) == 9
        and pretrained.authors_grid("HandManipulateBlockRotateXYZ-v1")[0].kind == "pose"
    )
    with pytest.raises(BadInput, match="no default advisers"):
        pretrained.authors_grid(ENV)
    with pytest.raises(BadInput, match="no Gymnasium env"):
        pretrained.check_env("NoSuchEnv-v9", 10, [])
    with pytest.raises(BadInput, match="quaternion|7-D|goal"):  # a pose adviser on a 1-D goal
        pretrained.check_env(ENV, 10, [parse_spec("pose:1,0,0.1/1,0.3,0.1")])
    with pytest.raises(BadInput, match="window"):
        pretrained.evaluate(ENV, away_from_the_goal, ADVISERS, [0], 10, 11)
    assert pretrained.default_steps(ENV) > 0 and pretrained.default_steps("FetchReach-v4") == 50


def test_a_refused_command_writes_nothing(tmp_path):
    out = tmp_path / "tuned"
    bad = policy_commands.TunePolicy(
        env=ENV, policy=(REACH,), adviser=(ADVISERS[1],), tune_seed=0, tune_episodes=5, validation_seed=3, out=str(out)
    )
    with pytest.raises(BadInput, match="overlap"):
        bad.run()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("a user's file")
    taken = policy_commands.EvalPolicy(env=ENV, policy=(REACH,), adviser=(ADVISERS[1],), out=str(tmp_path / "mine"))
    with pytest.raises(BadInput, match="not empty"):
        taken.run()
    with pytest.raises(BadInput, match="NoSuchEnv-v9"):
        policy_commands.EvalPolicy(env="NoSuchEnv-v9", policy=(REACH,), out=str(out)).run()
    assert not out.exists() and (tmp_path / "mine" / "notes.txt").read_text() == "a user's file"


def test_eval_policy_and_tune_policy_from_the_command_line(cli, tmp_path):
    out = tmp_path / "reach"
    done = cli("eval-policy", "--env", "FetchReach-v4", "--policy", REACH, "--episodes", "3", "--adviser",
               "antiwindup:1,1,0.3", "--jobs", "1", "--out", str(out), "--no-progress")  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert sorted(os.listdir(out)) == sorted(
        [".aac-jax-output", "SUMMARY.md", "config.json", "episodes.json", "errors.png", "summary.json", "traces.npz"]
    )
    episodes = json.loads((out / "episodes.json").read_text())
    assert (
        len(episodes) == 6
        and {e["seed"] for e in episodes} == {100, 101, 102}
        and all(e["steps"] == 50 for e in episodes)
    )
    none, advised = json.loads((out / "summary.json").read_text())["over episodes"]
    assert (
        advised["steady_state_error"]["point"] < none["steady_state_error"]["point"]
    )  # the authors' finding, at 50 steps
    tuned = tmp_path / "tuned"
    done = cli("tune-policy", "--env", ENV, "--policy", os.path.join(ROOT, "results", "compat", "sb3_mass_spring_damper.zip"),
               "--adviser", "antiwindup:1,0.5,0.5", "--adviser", "antiwindup:1,2,0.5", "--tune-episodes", "2",
               "--validation-episodes", "2", "--steps", "40", "--jobs", "1", "--out", str(tuned), "--no-progress")  # fmt: skip
    assert done.returncode == 0, done.stderr
    config, episodes = (json.loads((tuned / n).read_text()) for n in ("config.json", "episodes.json"))
    rows = [pretrained.Episode(**e) for e in episodes["tuning"]]
    assert config["chosen"] == summaries.best_against_baseline(
        summaries.summarise(rows, format_spec(pretrained.NO_ADVISER))
    )
    assert {e["seed"] for e in episodes["validation"]}.isdisjoint({e["seed"] for e in episodes["tuning"]})
