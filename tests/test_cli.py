"""The aac-jax command line, run as a real subprocess."""

import json
import os
import subprocess
import sys

import jax
import numpy as np
import pytest

from aac_jax.core import observation as obs_lib
from aac_jax.errors import BadInput
from aac_jax.run import checkpoint


def test_train_writes_every_output(trained_run):
    out, proc = trained_run
    for name in (
        "config.json",
        "checkpoint",
        "metrics.json",
        "train_metrics.csv",
        "eval_metrics.csv",
        "tensorboard",
        "curves.png",
        "summary.json",
    ):
        assert os.path.exists(out / name), name
    assert os.listdir(out / "tensorboard")
    assert "steady-state err" in proc.stdout and "PID(1.3,0.1,0.1" in proc.stdout
    meta = json.loads((out / "config.json").read_text())
    assert meta["seeds"] == [1, 2]
    assert meta["train_config"]["hyper"]["train_adviser"] == [1.3, 0.01, 0.01, 0.1]
    metrics = json.loads((out / "metrics.json").read_text())
    assert np.asarray(metrics["eval"]["steady_state_error"]).shape == (2, 2, 2)
    rows = (out / "eval_metrics.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 2 * 2 * 2
    assert not [p for p in os.listdir(out.parent) if ".partial-" in p]


def test_checkpoint_restores_into_a_working_policy(trained_run):
    out, _ = trained_run
    program, seeds, sac = checkpoint.load_run(str(out))
    assert seeds == [1, 2]
    env = program.env
    x = np.zeros((1, obs_lib.input_size(env)), np.float32)
    params = jax.tree.map(lambda leaf: leaf[0], sac.actor_params)
    action = program.agent.policy(params)(x)
    assert action.shape == (1, env.action_size) and np.all(np.isfinite(np.asarray(action)))
    seed0, seed1 = (np.asarray(leaf) for leaf in jax.tree.leaves(sac.actor_params)[-1:] * 2)
    assert not np.allclose(
        np.asarray(jax.tree.leaves(sac.actor_params)[-1])[0], np.asarray(jax.tree.leaves(sac.actor_params)[-1])[1]
    )


def test_exported_actors_stand_in_for_the_checkpoint(trained_run, tmp_path):
    import shutil

    out, _ = trained_run
    _, _, sac = checkpoint.load_run(str(out))
    slim = tmp_path / "slim"
    slim.mkdir()
    shutil.copy(out / "config.json", slim / "config.json")
    shutil.copytree(out / "checkpoint", slim / "checkpoint")
    path = checkpoint.export_actors(str(slim))
    shutil.rmtree(slim / "checkpoint")
    program, seeds, actors = checkpoint.load_actors(str(slim))
    assert seeds == [1, 2] and os.path.getsize(path) < 1_000_000
    for saved, loaded in zip(jax.tree.leaves(sac.actor_params), jax.tree.leaves(actors)):
        np.testing.assert_array_equal(np.asarray(saved), np.asarray(loaded))
    _, run, params = checkpoint.load_actor(str(slim), 1)
    assert run == 2 and jax.tree.leaves(params)[0].shape == jax.tree.leaves(actors)[0].shape[1:]
    # the same actors in a program of other env settings (a GPU run's actors on a CPU's backend)
    other, _, same = checkpoint.load_actors(str(slim), {"max_steps": 123})
    assert other.env.max_steps == 123 and program.env.max_steps != 123
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(actors), jax.tree.leaves(same)))
    with pytest.raises(checkpoint.CheckpointError, match="exported actors only"):
        checkpoint.load_actors(str(out), {"max_steps": 123})
    (slim / checkpoint.ACTORS_FILE).write_bytes(b"\x80")
    with pytest.raises(checkpoint.CheckpointError, match="does not match"):
        checkpoint.load_actors(str(slim))


def test_missing_checkpoint_is_a_clear_error(tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match="not an aac-jax run directory"):
        checkpoint.load_run(str(tmp_path))
    with pytest.raises(checkpoint.CheckpointError, match="does not exist"):
        checkpoint.load_run(str(tmp_path / "nope"))


@pytest.mark.parametrize(
    "args, message",
    [
        (["--train-adviser", "1.3,0.01"], "kp,ki,kd"),
        (["--train-adviser", "a,b,c"], "numbers"),
        (["--eval-adviser", "1,nan,0"], "finite"),
        (["--eval-adviser", "1,0,0,0"], "T must be > 0"),
        (["--eval-adviser", "1,0,0,-1"], "T must be > 0"),
        (["--env", "cartpole"], "mass_spring_damper, quadcopter, robot_arm (or module:ClassName"),
        (["--her", "sometimes"], "HER strategy"),
        (["--seeds", "0"], "must be >= 1"),
        (["--seeds", "-3"], "must be >= 1"),
        (["--gamma", "nan"], "finite"),
        (["--env-set", "masss=1"], "valid settings"),
        (["--env-set", "max_steps=-5"], "max_steps must be >= 1"),
        (["--seeds", "4096", "--buffer-size", "1000000"], "GiB of state (replay buffers included)"),
        (["--env", "robot_arm", "--variant", "heavy"], "valid variants: paper, physical"),
        (["--env-set", "variant=physical"], "not an env override"),
        (["--algo", "ppo"], "unknown algo 'ppo'; valid: sac, td3"),
        (["--algo", "td3", "--agent-set", "policy_dealy=2"], "td3 has no setting 'policy_dealy'"),
        (["--algo", "td3", "--agent-set", "target_noise=-1"], "target_noise must be a finite number >= 0"),
        (["--agent-set", "policy_delay=2"], "sac has no setting 'policy_delay'"),
    ],
)
def test_bad_input_one_clear_message_and_no_output(tmp_path, args, message, cli_in_process, tiny_args):
    out = tmp_path / "run"
    proc = cli_in_process("train", "--out", str(out), *tiny_args, *args)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr  # one line, tyro's box folded
    assert not out.exists()
    assert os.listdir(tmp_path) == []


def test_unwritable_output_path(tmp_path, cli, tiny_args):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    proc = cli("train", "--out", str(blocker / "run"), *tiny_args)
    assert proc.returncode == 2
    assert "is a file, not a folder; pass another --out" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert os.listdir(tmp_path) == ["file"]


def test_a_users_folder_is_never_replaced(tmp_path, cli, tiny_args):
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep").write_text("x")
    for extra in ((), ("--overwrite",)):
        proc = cli("train", "--out", str(out), *tiny_args, *extra)
        assert proc.returncode == 2 and "not written by aac-jax" in proc.stderr
        assert "pass another --out" in proc.stderr and "--overwrite" not in proc.stderr.split("error:")[-1]
        assert os.listdir(out) == ["keep"] and (out / "keep").read_text() == "x"


def test_envs_lists_the_registry(cli, cli_in_process):
    proc = cli("envs", "--json")
    assert proc.returncode == 0
    listing = json.loads(proc.stdout)
    assert listing["mass_spring_damper"]["goal"] == 4
    assert listing["robot_arm"]["variants"] == ["paper", "physical"]
    assert listing["quadcopter"]["variants"] == ["paper", "px4_1400g"]
    text = cli_in_process("envs")
    assert "quadcopter:" in text.stdout and "variants: paper, px4_1400g" in text.stdout


def test_envs_without_the_compat_extra_lists_the_fetch_envs_as_needing_it():
    """A plain install has no Gymnasium-Robotics: `envs` still lists every env and exits 0, each
    Fetch env with what it needs, in place of a refusal of the whole listing."""
    import subprocess
    import sys

    program = (
        "import sys; sys.modules['gymnasium_robotics'] = None  # as on an install without the compat extra\n"
        "from aac_jax import cli; sys.exit(cli.main(['envs']))"
    )
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = {line.split(":", 1)[0]: line for line in done.stdout.splitlines()}
    for name in ("fetch_reach", "fetch_push", "fetch_pick_and_place"):
        assert "not available here" in lines[name] and "pip install -e '.[compat]'" in lines[name]
    assert "variants: paper, px4_1400g" in lines["quadcopter"]


def test_help_documents_every_setting(cli):
    proc = cli("train", "--help")
    assert proc.returncode == 0
    for flag in ("--total-steps", "--q-lr", "--recompute-termination", "--eval-adviser", "--her-k"):
        assert flag in proc.stdout
    assert "Relabelled goals per real one" in proc.stdout


@pytest.mark.parametrize("env, variant", [("robot_arm", "paper"), ("quadcopter", "px4_1400g")])
def test_cli_trains_the_other_envs(tmp_path, cli, tiny_args, env, variant):
    """SAC + HER + a PID training adviser from the command line, on the arm and the quadcopter.

    (An mjx.step env, the example puck, trains from the CLI in test_registry.py; the arm's physical
    variant is stepped in test_robot_arm.py.)"""
    out = tmp_path / "run"
    args = [a for a in tiny_args if a not in ("--env-set", "max_steps=200")]
    proc = cli(
        "train",
        "--env",
        env,
        "--variant",
        variant,
        "--her",
        "future",
        "--train-adviser",
        "1.3,0.01,0.01",
        "--eval-adviser",
        "1,0,0",
        "--eval-adviser",
        "1.3,0.1,0.1",
        "--seeds",
        "1",
        "--out",
        str(out),
        "--env-set",
        "max_steps=100",
        *args,
        timeout=400,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    config = json.loads((out / "config.json").read_text())["train_config"]
    assert config["env"] == env and config["variant"] == variant
    rows = json.loads((out / "summary.json").read_text())["summary"]
    assert len(rows) == 2 and all(np.isfinite(row["steady_state_error"]["mean"]) for row in rows)
    assert f"{env}, SAC+HER, HER=future, training adviser" in proc.stdout  # the agent is named in the header


def test_every_command_has_help(cli, capsys):
    from aac_jax import cli as cli_lib

    listing = cli()  # the real entry point, once: no command lists them all, exit 2
    assert listing.returncode == 2 and all(name in listing.stdout for name in cli_lib.commands())
    for name in cli_lib.commands():
        assert cli_lib.main([name, "--help"]) == 0
        out = capsys.readouterr().out
        assert f"usage: aac-jax {name}" in out and "show this help message" in out


def test_config_sets_the_defaults_that_flags_override(trained_run):
    from aac_jax import cli as cli_lib
    from aac_jax.advising.specs import Gains

    out, _ = trained_run
    command = cli_lib.parse(["train", "--config", str(out / "config.json"), "--q-lr", "0.002"])
    assert command.config.hyper.train_adviser == Gains(1.3, 0.01, 0.01)  # from the run
    assert command.config.hyper.eval_advisers == (Gains(1, 0, 0), Gains(1.3, 0.1, 0.1))
    assert command.config.hyper.q_lr == 0.002  # the flag wins
    again = cli_lib.parse(["train", "--config", str(out), "--eval-adviser", "2,0,0"])
    assert again.config.hyper.eval_advisers == (Gains(2, 0, 0),)  # a repeated flag replaces, not extends


def test_typed_flags_reach_the_config():
    from aac_jax import cli as cli_lib

    command = cli_lib.parse(
        ["train", "--random-warmup", "no", "--hidden-sizes", "32,16", "--env-set", "max_steps=300",
         "--env-set", "physics=mjx", "--her", "none", "--seeds", "3", "--overwrite"]
    )  # fmt: skip
    settings = command.config
    assert settings.random_warmup is False and settings.hidden_sizes == (32, 16) and settings.her == "none"
    assert settings.env_overrides == (("max_steps", 300), ("physics", "mjx"))
    assert command.seeds == 3 and command.overwrite is True


def test_an_internal_error_is_not_called_bad_input(monkeypatch):
    """Anything but BadInput propagates (a traceback and exit status 1 from Python), never exit 2;
    a ValueError of JAX's or NumPy's is a bug too."""
    from aac_jax import cli as cli_lib
    from aac_jax.run import commands

    def broken(self):
        raise RuntimeError("INTERNAL: out of memory")

    monkeypatch.setattr(commands.Envs, "run", broken)
    with pytest.raises(RuntimeError, match="INTERNAL"):
        cli_lib.main(["envs"])
    monkeypatch.setattr(commands.Envs, "run", lambda self: (_ for _ in ()).throw(ValueError("jax: bad shape")))
    with pytest.raises(ValueError, match="bad shape"):
        cli_lib.main(["envs"])
    monkeypatch.setattr(commands.Envs, "run", lambda self: (_ for _ in ()).throw(BadInput("bad value")))
    assert cli_lib.main(["envs"]) == 2


def _copy_run(trained_run, tmp_path):
    import shutil

    out, _ = trained_run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    return copy


def _one_line_naming(err, path):
    text = str(err.value)
    assert "\n" not in text and len(text) < 400 and str(path) in text, text
    assert "Traceback" not in text and "strict=False" not in text and "tensorstore" not in text.lower(), text
    return text


def test_a_truncated_checkpoint_is_one_line_naming_it(trained_run, tmp_path):
    from aac_jax.run import checkpoint

    copy = _copy_run(trained_run, tmp_path)
    files = sorted((copy / "checkpoint").rglob("*"), key=lambda p: p.stat().st_size if p.is_file() else -1)
    biggest = files[-1]
    biggest.write_bytes(biggest.read_bytes()[: biggest.stat().st_size // 3])
    with pytest.raises(BadInput) as err:
        checkpoint.load_run(str(copy))
    assert "damaged" in _one_line_naming(err, copy / "checkpoint")


def test_a_checkpoint_of_another_env_is_one_line_without_orbax_advice(trained_run, tmp_path):
    from aac_jax.run import checkpoint

    copy = _copy_run(trained_run, tmp_path)
    meta = json.loads((copy / "config.json").read_text())
    meta["train_config"]["env"] = "robot_arm"
    meta["train_config"]["env_overrides"] = []
    (copy / "config.json").write_text(json.dumps(meta))
    with pytest.raises(BadInput) as err:
        checkpoint.load_run(str(copy))
    assert "does not match" in _one_line_naming(err, copy / "checkpoint")


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")
def test_a_checkpoint_of_another_env_is_refused_before_orbax_reads_an_array(trained_run, tmp_path):
    """A read that fails part-way leaves Orbax's reads pending; collected later, inside another
    test's ast.parse, their errors broke Python 3.11.7's parser (CI). Nothing is left pending."""
    import gc

    from aac_jax.run import checkpoint

    copy = _copy_run(trained_run, tmp_path)
    meta = json.loads((copy / "config.json").read_text())
    meta["train_config"]["env"] = "robot_arm"
    meta["train_config"]["env_overrides"] = []
    (copy / "config.json").write_text(json.dumps(meta))
    with pytest.raises(BadInput, match="does not match"):
        checkpoint.load_run(str(copy))
    gc.collect()  # anything Orbax left pending raises here, as an unraisable exception


def test_a_damaged_checkpoint_moved_out_of_its_folder_is_one_line(trained_run, tmp_path):
    """Copied without the output folder's manifest, the checkpoint's own record of its files finds the
    damage before Orbax reads it, so stderr is the one line and no page of asyncio errors."""
    import shutil

    out, _ = trained_run
    loose = tmp_path / "loose"
    loose.mkdir()
    for name in ("checkpoint", "config.json", "checkpoint_meta.json"):
        (shutil.copytree if (out / name).is_dir() else shutil.copy)(out / name, loose / name)
    data = loose / "checkpoint" / "d"
    target = data / sorted(os.listdir(data))[0]
    target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])
    proc = subprocess.run([sys.executable, "-m", "aac_jax.cli", "eval", "--run", str(loose), "--eval-adviser", "1,0,0"],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines() == [
        f"aac-jax: error: {loose / 'checkpoint'}: this checkpoint is damaged or incomplete (changed since it was "
        f"written: d/{target.name})"
    ]


@pytest.mark.parametrize("damage", ["truncated", "not a run's", "binary"])
def test_a_damaged_config_json_is_one_line_naming_it(trained_run, tmp_path, damage):
    from aac_jax.run import checkpoint, reevaluate

    copy = _copy_run(trained_run, tmp_path)
    text = (copy / "config.json").read_text()
    (copy / "config.json").write_bytes(
        {"truncated": text[: len(text) // 2].encode(), "not a run's": b'{"hello": 1}', "binary": b"\xff\xfe\x00"}[
            damage
        ]
    )
    for load in (checkpoint.load_config, checkpoint.load_actors, reevaluate.run_dirs):
        with pytest.raises(BadInput) as err:
            load(str(copy))
        _one_line_naming(err, copy / "config.json")


def test_train_config_takes_any_file_name(trained_run, tmp_path):
    from aac_jax.run import checkpoint, commands

    out, _ = trained_run
    mine = tmp_path / "my settings.json"
    mine.write_text((out / "config.json").read_text())
    assert commands.base_config(str(mine)) == checkpoint.load_config(str(out))


def test_damaged_stability_and_metrics_files_are_one_line(trained_run, tmp_path):
    from aac_jax.design import stability
    from aac_jax.files import read_json

    bad = tmp_path / "stability.json"
    bad.write_text('{"model": {"a0": [1, 2')
    for load in (stability.load_model, read_json):
        with pytest.raises(BadInput) as err:
            load(str(bad))
        _one_line_naming(err, bad)


def test_an_adaptive_adviser_trains_and_evaluates_from_the_cli(cli, tiny_args, tmp_path):
    out = tmp_path / "adaptive"
    proc = cli("train", "--env", "mass_spring_damper", "--her", "none", "--train-adviser", "adaptive:1.3,0.01,0.01,0.1,1,2",
               "--eval-adviser", "1,0,0", "--eval-adviser", "adaptive:1.3,0.1,0.1,0.1,3,2", "--seeds", "1",
               "--out", str(out), *tiny_args, timeout=240)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "adaptive(1.3,0.1,0.1,T=0.1,rate=3,max=2)" in proc.stdout
    saved = json.loads((out / "config.json").read_text())["train_config"]["hyper"]
    assert saved["train_adviser"] == ["adaptive", 1.3, 0.01, 0.01, 0.1, 1.0, 2.0]
    rows_file = tmp_path / "rows.json"
    proc = cli("eval", "--run", str(out), "--eval-adviser", "1.3,0.1,0.1", "--eval-adviser", "adaptive:1.3,0.1,0.1,0.1,3,2",
               "--perturb", "input_disturbance=0.1", "--env-set", "mass=0.65", "--json", str(rows_file),
               timeout=240)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "evaluated under: mass=0.65, input disturbance +0.1" in proc.stdout
    rows = json.loads(rows_file.read_text())["rows"]
    assert [r["eval_label"] for r in rows] == ["PID(1.3,0.1,0.1,T=0.1)", "adaptive(1.3,0.1,0.1,T=0.1,rate=3,max=2)"]
    assert rows[0]["perturbation"]["input_disturbance"] == 0.1 and rows[0]["env_set"] == [["mass", 0.65]]
    proc = cli("eval", "--run", str(out), "--eval-adviser", "1,0,0", "--perturb", "gain=2")
    assert proc.returncode == 2 and "NAME one of" in proc.stderr


def test_td3_trains_from_the_cli_and_its_run_reloads(cli_in_process, tiny_args, tmp_path):
    """``--algo td3`` with a setting of its own (through the CLI's own main, in process: train has
    real-subprocess tests of its own): the run records both, reports its own metrics (no temperature), and its
    checkpoint (keyed on TD3's state) reloads into an actor that acts."""
    import jax

    from aac_jax.core import evaluate as eval_lib
    from aac_jax.run import checkpoint

    out = tmp_path / "td3"
    proc = cli_in_process(
        "train", "--env", "mass_spring_damper", "--her", "future", "--algo", "td3", "--agent-set", "policy_delay=3",
        "--eval-adviser", "1,0,0", "--eval-adviser", "1.3,0.1,0.1", "--seeds", "1", "--out", str(out), *tiny_args,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    config = json.loads((out / "config.json").read_text())["train_config"]
    assert config["algo"] == "td3" and config["agent_settings"] == [["policy_delay", 3]]
    train = json.loads((out / "metrics.json").read_text())["train"]
    assert "alpha" not in train and "entropy" not in train  # TD3 reports its own metrics: no temperature
    assert np.all(np.isfinite(np.asarray(train["critic_loss"])))
    summary = json.loads((out / "summary.json").read_text())["summary"]
    assert [row["adviser"] for row in summary] == ["none (1,0,0)", "PID(1.3,0.1,0.1,T=0.1)"]
    program, _, actors = checkpoint.load_actors(str(out))
    assert program.config.algo == "td3" and dict(program.config.agent_settings) == {"policy_delay": 3}
    state = program.env.reset(jax.random.PRNGKey(0))
    action = program.agent.policy(jax.tree.map(lambda a: a[0], actors))(eval_lib.policy_input(state))
    assert action.shape == (program.env.action_size,) and np.all(np.abs(np.asarray(action)) <= 1)
