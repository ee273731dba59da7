"""The public env registry: the GoalEnv protocol checked at registration, envs from outside the
package by module:ClassName or file.py:ClassName, and the example env trained end to end."""

import dataclasses
import json
import os
import sys
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.envs import GoalEnv, Rules
from aac_jax.errors import BadInput

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PUCK = os.path.join(ROOT, "examples", "tilted_puck.py") + ":TiltedPuck"


@dataclasses.dataclass(frozen=True)
class GoodConfig:
    dt: float = 0.1
    max_steps: int = 50


def _rule(*args):
    return jnp.zeros(())


class Broken(GoalEnv):
    """No physics hooks but _sample_initial, no name, no rules."""

    def _sample_initial(self, key):
        return None, jnp.zeros(2)


def test_registering_a_broken_env_names_what_is_missing():
    with pytest.raises(ValueError) as err:
        envs.register("broken", Broken, GoodConfig)
    message = str(err.value)
    for part in ("_eval_initial", "_physics_step", "_observe", "name", "rules"):
        assert part in message
    assert "_sample_initial" not in message  # the one it has
    assert "broken" not in envs.names()


def test_registering_bad_configs_and_non_envs_is_refused():
    @dataclasses.dataclass
    class Mutable:
        dt: float = 0.1

    @dataclasses.dataclass(frozen=True)
    class NoDefault:
        dt: float

    class Fine(GoalEnv):
        name = "fine"
        rules = Rules(_rule, _rule, _rule)
        _sample_initial = _eval_initial = _physics_step = _observe = lambda self, *a: None

    with pytest.raises(ValueError, match="not frozen"):
        envs.register("mutable", Fine, Mutable)
    with pytest.raises(ValueError, match="without a default: dt"):
        envs.register("nodefault", Fine, NoDefault)
    with pytest.raises(ValueError, match="not a subclass of aac_jax.envs.GoalEnv"):
        envs.register("plain", object, GoodConfig)
    with pytest.raises(ValueError, match="rules.is_failure is not callable"):
        envs.register("norule", type("NoRule", (Fine,), {"rules": Rules(_rule, _rule, None)}), GoodConfig)
    with pytest.raises(ValueError, match="already registered"):
        envs.register("mass_spring_damper", Fine, GoodConfig)
    assert envs.protocol_problems(Fine, GoodConfig) == []


def test_a_built_env_with_bad_sizes_is_refused():
    class NoSizes(GoalEnv):
        name = "no_sizes"
        config_class = GoodConfig
        rules = Rules(_rule, _rule, _rule)
        _sample_initial = _eval_initial = _physics_step = _observe = lambda self, *a: None

        def __init__(self, config):
            self.config, self.dt, self.max_steps = config, config.dt, config.max_steps
            self.observation_size, self.goal_size, self.action_size, self.num_eval_episodes = 3, 0, 1, 1

    envs.register("no_sizes", NoSizes, GoodConfig, replace=True)
    with pytest.raises(ValueError, match="goal_size must be a positive integer, got 0"):
        envs.make("no_sizes")


@pytest.mark.parametrize(
    "name, message",
    [
        ("no_such_module_here:Env", "cannot import module 'no_such_module_here'"),
        ("examples/missing.py:Env", "no file 'examples/missing.py'"),
        (os.path.join(ROOT, "examples", "tilted_puck.py") + ":Nope", "has no 'Nope'"),
        (os.path.join(ROOT, "examples", "tilted_puck.py") + ":TiltedPuckConfig", "names no config dataclass"),
        ("cartpole", "valid envs: "),
    ],
)
def test_bad_env_names_are_clear_errors(name, message):
    with pytest.raises(ValueError, match=message):
        envs.make(name)


def test_the_example_env_follows_the_protocol_and_shares_its_rules_with_her():
    env = envs.make(PUCK)
    assert env.name == "tilted_puck" and PUCK in envs.names()
    state = env.eval_reset(0)
    step = jax.jit(env.step)
    for _ in range(40):
        state = step(state, jnp.zeros(2))
    # with no push the tilt pulls the puck along +x: the disturbance an adviser must remove
    assert float(state.obs.achieved_goal[0]) > 0.2 and float(state.obs.achieved_goal[2]) > 0.3
    # the rules vectorise over a batch of relabelled goals, as HER calls them
    goals = jnp.stack([state.obs.achieved_goal, state.obs.desired_goal])
    rewards = env.compute_reward(jnp.stack([state.obs.achieved_goal] * 2), goals, jnp.zeros((2, 2)), goals)
    success = env.is_success(jnp.stack([state.obs.achieved_goal] * 2), goals)
    assert rewards.shape == (2,) and bool(success[0]) and not bool(success[1])
    assert float(rewards[0]) > float(rewards[1])


def test_the_example_trains_from_the_python_api(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("tilted_puck_example", PUCK.rsplit(":", 1)[0])
    example = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = example  # dataclasses look their module up
    spec.loader.exec_module(example)
    # the suite's persistent cache (conftest) keeps this program for the CLI test below, which trains the same one
    example.main(["--total-steps", "400", "--eval-interval", "200", "--seeds", "1", "--hidden-sizes", "16,16"])
    out = capsys.readouterr().out
    assert "none (1,0,0)" in out and "PID(1.3,0.1,0.1,T=0.1)" in out


# the example's own TrainConfig (main above, with its flags), so the compiled program is the one
# the Python API test just cached
EXAMPLE_AS_CLI = ["--total-steps", "400", "--eval-interval", "200", "--learning-starts", "200", "--hidden-sizes", "16,16",
                  "--eval-horizon", "200", "--steady-state-window", "50", "--eval-adviser", "1,0,0",
                  "--eval-adviser", "1.3,0.1,0.1", "--no-progress"]  # fmt: skip


def test_the_example_trains_and_evaluates_from_the_cli_from_any_directory(tmp_path, cli):
    import shutil

    mine = tmp_path / "mine"
    mine.mkdir()
    for name in ("tilted_puck.py", "tilted_puck.xml"):
        shutil.copy(os.path.join(ROOT, "examples", name), mine / name)
    out = tmp_path / "puck"
    proc = cli("train", "--env", "tilted_puck.py:TiltedPuck", "--out", str(out), *EXAMPLE_AS_CLI, cwd=str(mine))
    assert proc.returncode == 0, proc.stderr[-3000:]
    saved = json.load(open(out / "config.json"))
    assert saved["train_config"]["env"] == f"{mine / 'tilted_puck.py'}:TiltedPuck"  # absolute: loads anywhere
    assert saved["env_source"]["path"] == str(mine / "tilted_puck.py") and len(saved["env_source"]["sha256"]) == 64
    from aac_jax.advising.adviser import PID
    from aac_jax.core import observation as obs_lib
    from aac_jax.run import checkpoint

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        program, _, params = checkpoint.load_actor(str(out), 0)  # from this (another) directory
    assert not [w for w in caught if "has changed since" in str(w.message)]  # the file is unchanged
    assert type(program.env).__name__ == "TiltedPuck"

    # the reloaded actor acts on the reloaded env's observation (stepping it is the example's own
    # test, test_the_example_trains_from_the_python_api; the evaluation of a run is tested in test_cli)
    o = program.env.eval_reset(0, PID(1.3, 0.1, 0.1))
    action = program.agent.policy(params)(obs_lib.extended(o.obs.observation, o.obs.achieved_goal, o.synthetic_error))
    assert action.shape == (program.env.action_size,) and np.all(np.abs(np.asarray(action)) <= 1)

    with open(mine / "tilted_puck.py", "a") as f:
        f.write("\n# edited after training\n")
    with pytest.warns(UserWarning, match="has changed since this run was trained"):
        assert checkpoint.load_config(str(out)).env == saved["train_config"]["env"]


class WrongGoal(GoalEnv):
    """A point mass whose _observe returns a 3-vector achieved goal against a declared goal_size of 2."""

    name = "wrong_goal"
    config_class = GoodConfig
    rules = Rules(_rule, _rule, _rule)

    def __init__(self, config, achieved=3):
        self.config, self.dt, self.max_steps, self.achieved = config, config.dt, config.max_steps, achieved
        self.observation_size, self.goal_size, self.action_size, self.num_eval_episodes = 4, 2, 2, 1

    def _sample_initial(self, key):
        return jnp.zeros(4), jax.random.uniform(key, (2,))

    def _eval_initial(self, index):
        return jnp.zeros(4), jnp.ones(2)

    def _physics_step(self, data, action):
        return data + jnp.concatenate([action, action]) * self.dt

    def _observe(self, data):
        return data, data[: self.achieved]


class StepChangesTheState(WrongGoal):
    name = "step_changes_the_state"

    def __init__(self, config):
        super().__init__(config, achieved=2)

    def _physics_step(self, data, action):
        return data[:2]


def test_hooks_that_do_not_fit_the_declared_sizes_are_named_at_make():
    envs.register("wrong_goal", WrongGoal, GoodConfig, replace=True)
    with pytest.raises(BadInput, match=r"_observe\(data\) returns an achieved goal of float32\[3\], but the env "):
        envs.make("wrong_goal")
    envs.register("step_changes_the_state", StepChangesTheState, GoodConfig, replace=True)
    with pytest.raises(BadInput, match=r"_physics_step\(data, action\) returns a physics state unlike"):
        envs.make("step_changes_the_state")


def test_a_plugin_envs_declared_ranges_are_enforced_by_make():
    """An env's config_ranges show in --help; envs.make enforces them for a plug-in env too (the
    shipped envs check theirs themselves), the declared fields alone."""
    import dataclasses

    from aac_jax.envs.mass_spring_damper import MassSpringDamper, MassSpringDamperConfig
    from aac_jax.envs.validation import POSITIVE

    @dataclasses.dataclass(frozen=True)
    class DampedConfig(MassSpringDamperConfig):
        damping: float = 0.5
        note: object = None  # an undeclared field of any type is left alone

    class Damped(MassSpringDamper):
        name = "damped_ranges"
        config_ranges = {"damping": POSITIVE}

        def __init__(self, config=DampedConfig()):
            super().__init__(MassSpringDamperConfig())
            self.config = config

    envs.register("damped_ranges", Damped, DampedConfig, replace=True)
    try:
        assert envs.make("damped_ranges", damping=0.2, note=object()).config.damping == 0.2
        with pytest.raises(BadInput, match="damped_ranges: damping must be"):
            envs.make("damped_ranges", damping=-1.0)
    finally:
        envs.unregister("damped_ranges")
