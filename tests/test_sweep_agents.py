"""Sweeps over several agents: ``algos = ["sac", "td3"]`` trains one program per agent and
reports each; a bad agent in a spec is refused.  (Beside tests/test_sweep.py, in a file of its
own so that the parallel test run can place it apart from that file's sweeps.)"""

import json

import numpy as np
import pytest

from aac_jax.run.sweep import spec as sweep


def test_a_sweep_with_two_agents_trains_each_and_reports_both(tmp_path, cli_in_process):
    """``algos = ["sac", "td3"]``: one program per agent, a folder each, SAC+HER and TD3+HER rows;
    the TD3 checkpoint (keyed on TD3's own state) restores to actors that act in [-1, 1].  (Through
    the CLI's own main, in process: sweep has real-subprocess tests of its own.)"""
    import jax

    from aac_jax.core import observation as obs_lib
    from aac_jax.run import checkpoint

    train = "\n".join(f"{k} = {v}" for k, v in TWO_AGENT_TRAIN.items())
    path = tmp_path / "agents.toml"
    path.write_text(
        'name = "agents"\nenvs = ["mass_spring_damper"]\nalgos = ["sac", "td3"]\nseeds = [1, 2]\nher = ["future"]\n'
        "train_advisers = [[1, 0, 0]]\neval_advisers = [[1, 0, 0], [1.3, 0.1, 0.1]]\n"
        f"[train]\n{train}\n"
    )
    out = tmp_path / "out"
    proc = cli_in_process("sweep", str(path), "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [(r["algorithm"], r["strategy"].split(" [")[0]) for r in rows] == [
        ("SAC+HER", "no adviser"),
        ("SAC+HER", "evaluate adviser"),
        ("TD3+HER", "no adviser"),
        ("TD3+HER", "evaluate adviser"),
    ]
    assert "| mass_spring_damper | TD3+HER |" in (out / "RESULTS.md").read_text()
    program, runs, actors = checkpoint.load_actors(str(out / "mass_spring_damper-td3"))
    assert program.config.algo == "td3" and len(runs) == 2
    env = program.env
    state = env.reset(jax.random.PRNGKey(0))
    x = obs_lib.extended(state.obs.observation, state.obs.achieved_goal, state.synthetic_error)
    actions = [program.agent.policy(jax.tree.map(lambda a: a[i], actors))(x) for i in range(2)]
    assert all(np.all(np.abs(np.asarray(a)) <= 1) for a in actions)
    assert not np.allclose(actions[0], actions[1])  # two seeds, two actors
    config = json.loads((out / "config.json").read_text())
    assert set(config["train_configs"]) == {"mass_spring_damper-sac", "mass_spring_damper-td3"}


TWO_AGENT_TRAIN = {
    "total_steps": 400,
    "eval_interval": 200,
    "eval_horizon": 60,
    "steady_state_window": 20,
    "learning_starts": 100,
    "buffer_size": 3000,
    "hidden_sizes": "[16, 16]",
    "batch_size": 16,
    "env_overrides": '[["max_steps", 200]]',
}


@pytest.mark.parametrize(
    "text, message",
    [
        ('algos = ["sac", "ppo"]\n', "algos must be distinct agents among sac, td3"),
        ('algos = ["td3", "td3"]\n', "algos must be distinct agents"),
        ('[train]\nalgo = "td3"\n', r"choose the agents with algos = \[...\]"),
        ('algos = ["td3"]\n[train]\nagent_settings = [["policy_delay", 0]]\n', "policy_delay must be an integer"),
    ],
)
def test_a_bad_agent_in_a_spec_is_refused(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n' + text)
    with pytest.raises(ValueError, match=message):
        sweep.load_spec(str(path))
