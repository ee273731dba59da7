"""The agents' contract: every registered agent (``aac_jax.agents.names()``) trains, is
checkpointed, restores, acts and is reported in one sweep with ``algos`` = all of them; a bad
agent in a spec, or one that breaks the protocol at registration, is refused.  (Beside
tests/test_sweep.py, in a file of its own so that the parallel test run can place it apart.)"""

import json
import sys
import types

import numpy as np
import pytest
from helpers import TINY_TOML

from aac_jax import agents
from aac_jax.run.sweep import spec as sweep


def test_every_registered_agent_trains_checkpoints_restores_evaluates_and_sweeps(tmp_path, cli_in_process):
    """One sweep over every agent: a program and a folder each, rows named by each agent's
    registered label, a checkpoint (keyed on the agent's own state) that restores to actors acting
    in [-1, 1], two seeds giving two actors, and ``aac-jax eval`` re-evaluating the restored
    weights.  (Through the CLI's own main, in process: sweep has real-subprocess tests of its own.)"""
    import jax

    from aac_jax.core import observation as obs_lib
    from aac_jax.run import checkpoint

    names = agents.names()
    assert len(names) >= 3
    path = tmp_path / "agents.toml"
    path.write_text(
        f'name = "agents"\nenvs = ["mass_spring_damper"]\nalgos = {json.dumps(list(names))}\nseeds = [1, 2]\n'
        'her = ["future"]\ntrain_advisers = [[1, 0, 0]]\neval_advisers = [[1, 0, 0], [1.3, 0.1, 0.1]]\n'
        f"[train]\n{TINY_TOML}\n"
    )
    out = tmp_path / "out"
    proc = cli_in_process("sweep", str(path), "--out", str(out), "--no-progress")
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "results.json").read_text())["rows"]
    assert [(r["algorithm"], r["strategy"].split(" [")[0]) for r in rows] == [
        (f"{agents.label(n)}+HER", s) for n in names for s in ("no adviser", "evaluate adviser")
    ]
    config = json.loads((out / "config.json").read_text())
    assert set(config["train_configs"]) == {f"mass_spring_damper-{n}" for n in names}
    for name in names:
        assert f"| mass_spring_damper | {agents.label(name)}+HER |" in (out / "RESULTS.md").read_text()
        program, runs, actors = checkpoint.load_actors(str(out / f"mass_spring_damper-{name}"))
        assert program.config.algo == name and len(runs) == 2
        state = program.env.reset(jax.random.PRNGKey(0))
        x = obs_lib.extended(state.obs.observation, state.obs.achieved_goal, state.synthetic_error)
        actions = [program.agent.policy(jax.tree.map(lambda a: a[i], actors))(x) for i in range(2)]
        assert all(np.all(np.abs(np.asarray(a)) <= 1) for a in actions)
        assert not np.allclose(actions[0], actions[1]), name  # two seeds, two actors
    evaluated = cli_in_process("eval", "--run", str(out), "--eval-adviser", "1,0,0")
    assert evaluated.returncode == 0, evaluated.stderr
    assert all(agents.label(n) in evaluated.stdout for n in names)


def test_an_agent_that_breaks_the_protocol_is_refused_naming_what_is_missing(monkeypatch):
    module = types.ModuleType("broken_agent")

    class Settings:  # not a dataclass, and no problems()
        pass

    class Broken:
        def init(self): ...

    Broken.Settings = Settings
    module.Broken = Broken
    monkeypatch.setitem(sys.modules, "broken_agent", module)
    agents.register("broken", "broken_agent:Broken", label="BROKEN")  # a reference: checked on first use
    try:
        with pytest.raises(
            ValueError, match="breaks the protocol: Broken has no build, act, policy, update; no Settings"
        ):
            agents.settings("broken")
        import dataclasses

        @dataclasses.dataclass  # an agent's own traced hyperparameters: frozen, with problems()
        class Hyper:
            lr: float = 1e-3

        Broken.Settings, Broken.Hyper = dataclasses.make_dataclass("Settings", [], frozen=True), Hyper
        Broken.Settings.problems = lambda self: []
        with pytest.raises(ValueError, match="its Hyper is not frozen; its Hyper has no problems"):
            agents.settings("broken")
        with pytest.raises(ValueError, match="lower-case identifier"):
            agents.register("Not An Id", "x:X")
        with pytest.raises(ValueError, match="already registered"):
            agents.register("sac", "broken_agent:Broken")
    finally:
        agents.unregister("broken")
    assert "broken" not in agents.names()


@pytest.mark.parametrize(
    "text, message",
    [
        ('algos = ["sac", "ppo"]\n', "algos must be distinct agents among sac, td3, ddpg"),
        ('algos = ["td3", "td3"]\n', "algos must be distinct agents"),
        ('[train]\nalgo = "td3"\n', r"choose the agents with algos = \[...\]"),
        ('algos = ["td3"]\n[train]\nagent_settings = [["policy_delay", 0]]\n', "policy_delay must be an integer"),
        ('[train]\nhyper = {agent_hyper = [["alpha_lr", -1]]}\n', "alpha_lr must be a finite number > 0"),
        ('algos = ["td3"]\n[train]\nhyper = {agent_hyper = [["alpha_lr", 1]]}\n', "td3 has no traced hyperparameter"),
    ],
)
def test_a_bad_agent_in_a_spec_is_refused(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text('name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n' + text)
    with pytest.raises(ValueError, match=message):
        sweep.load_spec(str(path))
