"""Outside policies as a researcher brings them, on a third-party env that ends its episode on
success (examples/goal_line.py): the tutorial's commands as pasted, --import and MODULE:ID with the
default episode length, the errors that name both ways to find an env, several policies with
intervals over policies, the per-step traces, and the gain search."""

import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TUTORIAL = os.path.join(ROOT, "docs", "tutorials", "pretrained.md")
NONE = "1,0,0,0.1"  # no adviser, as episodes.json writes it


def _block() -> str:
    text = open(TUTORIAL).read()
    block = re.search(r"<!-- third-party:begin -->\n```sh\n(.*?)```\n<!-- third-party:end -->", text, re.S)
    return block.group(1)


@pytest.fixture(scope="module")
def pasted(tmp_path_factory):
    """The tutorial's block, run as pasted by bash in a folder holding examples/goal_line.py."""
    where = tmp_path_factory.mktemp("pasted")
    os.makedirs(where / "examples")
    shutil.copy(os.path.join(ROOT, "examples", "goal_line.py"), where / "examples" / "goal_line.py")
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ["PATH"])
    done = subprocess.run(
        ["bash", "-e", "-c", _block()], cwd=where, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return where, done


def test_the_tutorials_third_party_example_runs_as_pasted_and_holds_the_goal(pasted):
    where, _ = pasted
    out = where / "runs" / "goal-line"
    episodes = json.loads((out / "episodes.json").read_text())
    assert all(e["steps"] == 100 for e in episodes)  # held past terminated, to the env's own 100 steps
    assert any(e["terminated_at"] for e in episodes)
    none = [e["steady_state_error"] for e in episodes if e["adviser"] == NONE]
    assert len(none) == 10
    np.testing.assert_allclose(none, 0.08, rtol=1e-3)  # the offset the policy keeps, not the approach
    summary = json.loads((out / "summary.json").read_text())["over episodes"]
    assert summary[1]["steady_state_reduction"]["low"] > 0.5  # the integral removes it
    traces = np.load(out / "traces.npz")["distance"]
    assert traces.shape == (len(episodes), 100) and np.isfinite(traces).all()
    assert "every episode ran 100 steps; in" in (out / "SUMMARY.md").read_text()


def test_the_search_reports_its_cost_and_chooses_by_the_rule(pasted):
    from aac_jax.advising.specs import format_spec
    from aac_jax.outside import pretrained, summaries

    where, _ = pasted
    out = where / "runs" / "goal-line-search"
    config = json.loads((out / "config.json").read_text())
    episodes = json.loads((out / "episodes.json").read_text())
    tuning = [pretrained.Episode(**e) for e in episodes["tuning"]]
    assert config["episodes_run"] == len(episodes["tuning"]) + len(episodes["validation"])
    assert len(config["search_rounds"]) == 2 and len(config["candidates"]) > 16  # the grid, then a refinement
    assert config["chosen"] == summaries.best_against_baseline(
        summaries.summarise(tuning, format_spec(pretrained.NO_ADVISER))
    )
    assert "cost:" in (out / "SUMMARY.md").read_text() and "round by round" in (out / "SUMMARY.md").read_text()


def test_an_env_that_is_not_found_names_both_ways_to_find_it(cli_in_process, tmp_path):
    done = cli_in_process(
        "eval-policy", "--env", "PandaReach-v3", "--policy", "x.zip", "--steps", "5", "--out", str(tmp_path / "o")
    )
    assert done.returncode == 2 and "--import PACKAGE" in done.stderr and "PACKAGE:PandaReach-v3" in done.stderr
    done = cli_in_process("eval-policy", "--env", "nosuchmod:Id-v0", "--policy", "x.zip", "--out", str(tmp_path / "o"))
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert (
        done.returncode == 2
        and len(lines) == 1
        and "ModuleNotFoundError" in lines[0]
        and "Traceback" not in done.stderr
    )


def test_module_colon_id_gives_the_envs_own_episode_length(monkeypatch):
    from aac_jax.outside import pretrained

    monkeypatch.chdir(ROOT)
    assert pretrained.default_steps("examples.goal_line:GoalLine-v0") == 100


def test_several_policies_give_intervals_over_policies(tmp_path, cli_in_process):
    """Two policies (one as a glob): a table over policies, one per policy, and an output folder named for the set."""
    for name, offset in (("a", 0.08), ("b", 0.04)):
        (tmp_path / f"policy_{name}.py").write_text(
            "import numpy as np\n"
            "def act(obs):\n"
            "    x, g = float(obs['achieved_goal'][0]), float(obs['desired_goal'][0])\n"
            f"    return np.array([np.clip(5.0 * (g - {offset} - x), -1, 1)], np.float32)\n"
        )
    monkeypatch_cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        done = cli_in_process("eval-policy", "--import", os.path.join(ROOT, "examples", "goal_line.py"),
                              "--env", "GoalLine-v0", "--policy", "policy_a.py:act", "--policy", "policy_b.py:act",
                              "--adviser", "antiwindup:1,2,0.2", "--episodes", "4", "--jobs", "1", "--no-progress")  # fmt: skip
    finally:
        os.chdir(monkeypatch_cwd)
    assert done.returncode == 0, done.stderr[-2000:]
    out = tmp_path / "runs" / "eval-policy-GoalLine-v0-policy_a-act-and-1-more"
    summary = json.loads((out / "summary.json").read_text())
    over = summary["over policies (each a policy's mean over its episodes)"]
    assert over[0]["episodes"] == 2 and len(summary) == 3  # 2 policies; then each policy's own table
    per = [np.mean([e["steady_state_error"] for e in json.loads((out / "episodes.json").read_text())
                    if e["adviser"] == NONE and e["policy"] == p]) for p in ("policy_a.py:act", "policy_b.py:act")]  # fmt: skip
    assert over[0]["steady_state_error"]["point"] == pytest.approx(np.mean(per))
