"""The remaining tracebacks and unclear lines, each now one line and exit 2 with nothing written:
a policy for another env, a damaged env file, a bad serial port, a link for an output folder, an
Optional flag out of range, a text file given as a checkpoint; and the hints that name commands
that work (a sweep's resume and restart, W&B's sync), SIGTERM handled like Ctrl-C."""

import os
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REACH = os.path.join(ROOT, "examples", "authors_policies", "FetchReach_pqe_sd100.pt")
SB3_MSD = os.path.join(ROOT, "results", "compat", "sb3_mass_spring_damper.zip")


def _one_line(done):
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr[-2000:]
    return lines[0]


@pytest.mark.parametrize(
    "env, policy, says",
    [
        ("FetchPush-v4", REACH, "it takes observation 10 (the env's: 25)"),  # a FetchReach actor on FetchPush
        ("mass_spring_damper", REACH, "observation 10 (the env's: 4)"),  # a Fetch actor on our env
        ("FetchReach-v4", SB3_MSD, "observation 4 (the env's: 10)"),  # an SB3 policy of our env on Fetch
    ],
)
def test_a_policy_for_another_env_is_refused_before_any_worker_starts(tmp_path, cli_in_process, env, policy, says):
    out = tmp_path / "out"
    line = _one_line(cli_in_process("eval-policy", "--env", env, "--policy", policy, "--adviser", "1,0,0",
                                    "--episodes", "1", "--out", str(out), "--no-progress"))  # fmt: skip
    assert f"the policy does not fit {env}" in line and says in line and not out.exists()


def test_a_policy_that_returns_the_wrong_action_shape_is_refused():
    from aac_jax.errors import BadInput
    from aac_jax.outside import pretrained

    env = pretrained.make_env("mass_spring_damper", 10)
    with pytest.raises(BadInput, match=r"returns actions of shape \(7,\), the env takes \(2,\)"):
        pretrained.check_policy(lambda obs: [0.0] * 7, env, "mass_spring_damper")
    with pytest.raises(BadInput, match="acting on its observation failed \\(KeyError"):
        pretrained.check_policy(lambda obs: obs["no such key"], env, "mass_spring_damper")


def test_a_damaged_env_file_is_one_line(tmp_path, cli_in_process):
    broken = tmp_path / "broken.py"
    broken.write_text("def f(:\n")
    raising = tmp_path / "raising.py"
    raising.write_text("raise RuntimeError('boom at import')\n")
    for path, says in ((broken, "SyntaxError"), (raising, "RuntimeError: boom at import")):
        out = tmp_path / "run"
        line = _one_line(cli_in_process("train", "--env", f"{path}:Env", "--out", str(out), "--no-progress"))
        assert "failed to import" in line and says in line and not out.exists()


def test_a_serial_port_that_is_not_there_writes_no_flight_folder(tmp_path, cli_in_process):
    out = tmp_path / "flight"
    argv = ["fly", "--mode", "velocity", "--goal", "0,0,0", "--connect", "/dev/nonexistent", "--out", str(out)]
    line = _one_line(cli_in_process(*argv))
    assert "no serial device /dev/nonexistent" in line and not out.exists()


def test_a_link_to_a_folder_is_named_as_a_link(tmp_path, cli_in_process, tiny_args):
    target = tmp_path / "real"
    target.mkdir()
    (tmp_path / "link").symlink_to(target)
    line = _one_line(cli_in_process("train", *tiny_args, "--out", str(tmp_path / "link")))
    assert "is a symbolic link" in line and "pass the folder itself" in line


@pytest.mark.parametrize(
    "argv, says",
    [
        (
            ["eval-policy", "--env", "mass_spring_damper", "--policy", SB3_MSD, "--steps", "0"],
            "--steps: must be >= 1, got 0",
        ),
        (["sim-vehicle", "--duration", "-1"], "--duration: must be > 0, got -1"),
    ],
)
def test_an_optional_flag_out_of_range_says_its_range(cli_in_process, argv, says):
    line = _one_line(cli_in_process(*argv))
    assert says in line and "no type matching" not in line


def test_a_text_file_given_as_a_checkpoint_says_torch_cannot_read_it(tmp_path, cli_in_process):
    text = tmp_path / "notes.pt"
    text.write_text("not a checkpoint\n")
    line = _one_line(cli_in_process("eval-policy", "--env", "mass_spring_damper", "--policy", str(text),
                                    "--adviser", "1,0,0", "--out", str(tmp_path / "o")))  # fmt: skip
    assert "is not a checkpoint of the authors' actors: torch cannot read it" in line


def test_the_sweeps_hints_name_commands_that_work(tmp_path):
    from aac_jax.errors import BadInput
    from aac_jax.run import commands, outputs
    from aac_jax.run.sweep import run as sweep_run
    from aac_jax.run.sweep import spec as sweep_spec

    spec_path = os.path.join(ROOT, "experiments", "smoke.toml")
    out = tmp_path / "sweep"
    partial = outputs.partial_dir(str(out))
    os.makedirs(partial)
    outputs.mark(partial)  # an interrupted sweep, of ours, without its identity file
    with pytest.raises(BadInput, match="start again with --overwrite instead of --resume"):
        sweep_run.run_sweep(sweep_spec.load_spec(spec_path), str(out), resume=True, show_progress=False)
    said = commands.Sweep(spec=spec_path, out=str(out)).interrupted()
    assert f"--out {out} --resume" in said and partial in said


def test_the_wandb_hint_names_the_final_folder(tmp_path, monkeypatch):
    from aac_jax.run import tracking

    settings = tracking.Settings(mode="offline")
    hint = tracking.sync_hint(settings, str(tmp_path / "run"))
    assert f"wandb sync {tmp_path / 'run'}/wandb/offline-run-*" in hint and ".partial" not in hint
    monkeypatch.delenv("WANDB_MODE", raising=False)
    assert tracking.sync_hint(tracking.Settings(), str(tmp_path)) is None


def test_sigterm_during_train_is_handled_like_ctrl_c(tmp_path, tiny_args):
    """A real process: SIGTERM while it trains ends it with the interrupted line and no partial folder."""
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "aac_jax.cli", "train", *tiny_args, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)  # fmt: skip
    partial = outputs_partial(out)
    deadline = time.time() + 120
    while not os.path.isdir(partial) and proc.poll() is None and time.time() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "interrupted; no output written" in err, err[-2000:]
    assert not os.path.exists(partial) and not out.exists()


def outputs_partial(out):
    from aac_jax.run import outputs

    return outputs.partial_dir(str(out))


def test_a_sigterm_whose_interrupt_was_swallowed_is_sent_again():
    """The interrupt SIGTERM raises can land where Python ignores exceptions (XLA's gc callback
    did, in CI): the handler sends the signal again until the command takes it."""
    script = (
        "import time\n"
        "from aac_jax.cli import _Termination\n"
        "t = _Termination(); t.install()\n"
        "try:\n"
        "    t.interrupt(None, None)  # as if raised inside a gc callback, which drops it\n"
        "except KeyboardInterrupt:\n"
        "    pass\n"
        "start = time.monotonic()\n"
        "try:\n"
        "    while time.monotonic() - start < 10: time.sleep(0.01)\n"
        "    print('not interrupted')\n"
        "except KeyboardInterrupt:\n"
        "    t.taken(); print(f'interrupted again after {time.monotonic() - start:.1f} s')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "interrupted again after" in done.stdout, done.stdout


class _CommandHitByAnInterruptInsideC:
    """What CI saw: SIGTERM landed in a Python hook that NumPy's C code called, and C reported a
    SystemError caused by the KeyboardInterrupt, which must still end the command as an interrupt."""

    def run(self):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            raise SystemError("returned a result with an exception set") from interrupt

    def interrupted(self):
        return "nothing kept"


def test_an_interrupt_reported_as_another_error_still_ends_as_interrupted(monkeypatch, capsys):
    from aac_jax import cli

    monkeypatch.setattr(cli, "parse", lambda argv: _CommandHitByAnInterruptInsideC())
    assert cli.main(["train"]) == 130
    assert capsys.readouterr().err.strip() == "aac-jax: interrupted; nothing kept"


def test_an_error_not_caused_by_an_interrupt_is_still_a_traceback(monkeypatch):
    from aac_jax import cli

    class Broken:
        def run(self):
            raise SystemError("a real bug")

    monkeypatch.setattr(cli, "parse", lambda argv: Broken())
    with pytest.raises(SystemError, match="a real bug"):
        cli.main(["train"])


# ---- every write checked before the work, every numeric flag bounded, one message each ----


@pytest.fixture
def unwritable(tmp_path):
    """A folder no file can be created in, as the user running the tests (root ignores a folder's
    mode, so then a read-only system folder)."""
    import tempfile

    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o555)
    for candidate in (str(folder), "/sys/kernel", "/sys"):
        try:
            with tempfile.NamedTemporaryFile(dir=candidate):
                continue
        except OSError:
            yield candidate
            folder.chmod(0o755)
            return
    folder.chmod(0o755)
    pytest.skip("no folder here refuses writes")


def _copy(run, tmp_path, name="run"):
    import shutil

    copy = tmp_path / name
    shutil.copytree(run, copy)
    return copy


def _damage_checkpoint(run):
    data = run / "checkpoint" / "d"
    target = data / sorted(os.listdir(data))[0]
    target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])


SHORT = ["--total-steps", "400", "--eval-interval", "200", "--learning-starts", "100", "--no-progress"]
"""A run short enough that only the size under test can be what is refused."""

CASES = {  # name: (argv with RUN, SWEEP, LOCKED, TMP placeholders, what the one line says)
    "eval --json unwritable": (["eval", "--run", "RUN", "--eval-adviser", "1,0,0", "--json", "LOCKED/rows.json"],
                               "cannot be written"),
    "stability --json unwritable": (["stability", "--run", "RUN", "--json", "LOCKED/s.json"], "cannot be written"),
    "tune --out unwritable": (["tune", "--run", "RUN", "--out", "LOCKED/h.png"], "cannot be written"),
    "render --out unwritable": (["render", "--run", "RUN", "--out", "LOCKED/r.gif"], "cannot be written"),
    "sim-vehicle --log unwritable": (["sim-vehicle", "--log", "LOCKED/v.log"], "cannot be written"),
    "fly --out unwritable": (["fly", "--mode", "velocity", "--goal=0,0,0", "--out", "LOCKED/flight"],
                             "cannot be written"),
    "fly --out a file": (["fly", "--mode", "velocity", "--goal=0,0,0", "--out", "TMP/precious.txt"],
                         "exists and is a file"),
    "tune --kp a billion values": (["tune", "--run", "RUN", "--kp", "0:1e9:1e-9"], "more than the 10,000 a range may"),
    "tune --kp --ki a huge grid": (["tune", "--run", "RUN", "--kp", "0:10:0.01", "--ki", "0:10:0.01"],
                                   "the gain grid holds 1,001 x 1,001 x 11 = 11,022,011 sets"),
    "tune --kp nan": (["tune", "--run", "RUN", "--kp", "nan"], "every number must be finite"),
    "tune --kd inf": (["tune", "--run", "RUN", "--kd", "inf"], "every number must be finite"),
    "tune --ki 0:nan:0.1": (["tune", "--run", "RUN", "--ki", "0:nan:0.1"], "every number must be finite"),
    "eval-policy --first-seed -5": (["eval-policy", "--env", "mass_spring_damper", "--policy", "RUN",
                                     "--first-seed", "-5"], "a seed must be in [0, 2^32), got -5"),
    "tune-policy --tune-seed -3": (["tune-policy", "--env", "mass_spring_damper", "--policy", "RUN",
                                    "--tune-seed", "-3"], "a seed must be in [0, 2^32), got -3"),
    "stability a damaged checkpoint": (["stability", "--run", "DAMAGED"], "this checkpoint is damaged or incomplete"),
    "render a damaged checkpoint": (["render", "--run", "DAMAGED", "--out", "TMP/r.gif"],
                                    "this checkpoint is damaged or incomplete"),
    "eval a damaged checkpoint": (["eval", "--run", "DAMAGED", "--eval-adviser", "1,0,0"],
                                  "this checkpoint is damaged or incomplete"),
    "eval-policy a damaged checkpoint": (["eval-policy", "--env", "mass_spring_damper", "--policy", "DAMAGED",
                                          "--adviser", "1,0,0"], "this checkpoint is damaged or incomplete"),
    "stability --min-r2 2": (["stability", "--run", "RUN", "--min-r2", "2"], "must be in (0, 1], got 2"),
    "train --out ''": (["train", "--out", ""], "--out is empty"),
    "train --eval-horizon a billion": (["train", *SHORT, "--eval-horizon", "1000000000", "--out", "TMP/big"],
                                       "GiB of device memory at once"),
    "train --batch-size 10^8": (["train", *SHORT, "--eval-horizon", "60", "--steady-state-window", "20",
                                 "--batch-size", "100000000", "--out", "TMP/big"], "GiB of device memory at once"),
    "render --run SWEEP": (["render", "--run", "SWEEP", "--out", "TMP/r.gif"], "is a whole sweep: pass one env's folder"),
    "sim-vehicle --run SWEEP": (["sim-vehicle", "--run", "SWEEP"], "is a whole sweep: pass one env's folder"),
    "train --overwrite an edited summary.txt": (["train", "--out", "EDITED", "--overwrite"],
                                                "were edited since (summary.txt (edited))"),
    "eval --json an edited file of ours": (["eval", "--run", "RUN", "--eval-adviser", "1,0,0", "--json",
                                            "TMP/ours.json"], "written by aac-jax but edited since"),
    "eval-policy --out unwritable": (["eval-policy", "--env", "mass_spring_damper", "--policy", "RUN",
                                      "--adviser", "1,0,0", "--out", "LOCKED/out"], "cannot be written"),
    "train --out a folder of the user's": (["train", "--out", "TMP/mine"],
                                           "was not written by aac-jax; pass another --out (nothing was changed)"),
    "eval --json under a file": (["eval", "--run", "RUN", "--eval-adviser", "1,0,0", "--json",
                                  "TMP/precious.txt/out.json"], "is a file, not a folder"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_case_of_round_three_is_one_line_and_writes_nothing(case, trained_run, smoke_run, tmp_path, unwritable,
                                                                  cli_in_process):  # fmt: skip
    import json

    from aac_jax import files

    argv, says = CASES[case]
    run = _copy(trained_run[0], tmp_path)
    damaged = _copy(trained_run[0], tmp_path, "damaged")
    _damage_checkpoint(damaged)
    edited = _copy(trained_run[0], tmp_path, "edited")
    with open(edited / "summary.txt", "a") as f:
        f.write("my notes on this run\n")
    (tmp_path / "precious.txt").write_text("mine\n")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.md").write_text("mine\n")
    files.write_json_file(str(tmp_path / "ours.json"), {"rows": []}, "aac-jax eval rows")
    ours = json.loads((tmp_path / "ours.json").read_text())
    (tmp_path / "ours.json").write_text(json.dumps({**ours, "my key": 1}))
    before = sorted(os.listdir(tmp_path))
    places = {"RUN": str(run), "SWEEP": str(smoke_run[0]), "LOCKED": unwritable, "TMP": str(tmp_path),
              "DAMAGED": str(damaged), "EDITED": str(edited)}  # fmt: skip
    for key in ("RUN", "SWEEP", "LOCKED", "TMP", "DAMAGED", "EDITED"):  # longest names are not prefixes of others
        argv = [a.replace(key, places[key]) if key in a else a for a in argv]
    line = _one_line(cli_in_process(*argv))
    assert says in line, line
    assert sorted(os.listdir(tmp_path)) == before  # nothing written beside the inputs
    assert (edited / "summary.txt").read_text().endswith("my notes on this run\n")
    assert json.loads((tmp_path / "ours.json").read_text())["my key"] == 1


ROUND_FOUR = {  # name: (argv, what the one line says): the misleading and silent cases a new user met
    "--agent-hyper without =": (["train", "--agent-hyper", "alpha_lr"],
                                "agent hyperparameters (--agent-hyper) are NAME=VALUE, got 'alpha_lr'"),
    "--agent-set without =": (["train", "--agent-set", "width"], "agent settings (--agent-set) are NAME=VALUE"),
    "--resume --overwrite": (["train", "--resume", "--overwrite"],
                             "--resume continues the interrupted run and --overwrite throws it away"),
    "--buffer-size 3e9": (["train", "--buffer-size", "3000000000"],
                          "buffer_size must be an integer in [1, 2,147,483,647] (the program counts in int32)"),
    "tune --run nope": (["tune", "--run", "nope"], "run directory 'nope' does not exist"),
    "--eval-adviser 1e308,0,0": (["train", "--eval-adviser", "1e308,0,0"],
                                 "adviser gains must be finite in float32 (at most 3.4e+38), got '1e308,0,0'"),
    "--eval-adviser antiwindup 1e308": (["train", "--eval-adviser", "antiwindup:1e308,0.3,0.1"],
                                        "antiwindup adviser gains must be finite in float32"),
    "--learning-starts 10^14": (["train", "--learning-starts", "100000000000000"],
                               "learning_starts must be an integer in [0, 2,147,483,647]"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(ROUND_FOUR))
def test_each_case_of_round_four_is_one_line_and_writes_nothing(case, tmp_path, cli_in_process):
    argv, says = ROUND_FOUR[case]
    out = tmp_path / "run"
    extra = ["--total-steps", "400", "--out", str(out), "--no-progress"] if argv[0] == "train" else []
    line = _one_line(cli_in_process(*argv, *extra))
    assert says in line and not out.exists()


SPEC = """
name = "repeats"
envs = ["mass_spring_damper"]
seeds = SEEDS
her = HER
train_advisers = TRAIN
eval_advisers = [[1, 0, 0, 0.1]]
"""


@pytest.mark.parametrize(
    "seeds, her, train, says",
    [
        ("[true]", '["future"]', "[[1, 0, 0, 0.1]]", "seeds must be distinct integers"),
        ("[1]", '["future", "future"]', "[[1, 0, 0, 0.1]]", "her must be distinct"),
        ("[1]", '["future"]', "[[1, 0, 0, 0.1], [1, 0, 0, 0.1]]", "train_advisers must be distinct"),
    ],
)
def test_a_sweep_with_a_boolean_seed_or_a_repeated_cell_is_refused(tmp_path, seeds, her, train, says):
    from aac_jax.errors import BadInput
    from aac_jax.run.sweep import spec as sweep

    spec = tmp_path / "repeats.toml"
    spec.write_text(SPEC.replace("SEEDS", seeds).replace("HER", her).replace("TRAIN", train))
    with pytest.raises(BadInput, match=says):
        sweep.load_spec(str(spec))


def test_a_sweep_refuses_resume_with_overwrite(tmp_path, cli_in_process):
    spec = os.path.join(ROOT, "experiments", "smoke.toml")
    out = tmp_path / "sweep"
    line = _one_line(cli_in_process("sweep", spec, "--out", str(out), "--resume", "--overwrite", "--no-progress"))
    assert "--resume continues the interrupted sweep and --overwrite throws it away" in line and not out.exists()


def test_a_run_that_would_make_no_update_says_so(tmp_path, cli_in_process, tiny_args):
    done = cli_in_process("train", *tiny_args, "--learning-starts", "999999", "--out", str(tmp_path / "run"))
    assert done.returncode == 0, done.stderr[-2000:]
    assert "warning: learning_starts (999,999) is not below total_steps (400): no update will run" in done.stderr


def test_a_stop_during_the_final_writes_resumes_to_the_same_files(tmp_path, cli_in_process, trained_run, monkeypatch):
    """A stop after the final checkpoint is written, before the metrics (every --resume then
    failed on Orbax's 'destination already exists'): the resume writes them all, as one run would
    (the shared trained run, of the same flags)."""
    from helpers import TRAINED_RUN_CLI as args

    from aac_jax.run import results

    reference, _ = trained_run
    written = results.write_metrics

    def stop(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(results, "write_metrics", stop)
    out = tmp_path / "run"
    stopped = cli_in_process("train", *args, "--out", str(out), "--checkpoint-every", "1")
    assert stopped.returncode == 130 and not out.exists(), stopped.stderr[-2000:]
    assert (tmp_path / ".run.partial" / "checkpoint").is_dir()  # the final checkpoint was written
    monkeypatch.setattr(results, "write_metrics", written)
    resumed = cli_in_process("train", *args, "--out", str(out), "--resume", "--checkpoint-every", "1")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    for name in ("metrics.json", "eval_metrics.csv", "train_metrics.csv", "summary.txt"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name


def test_a_live_output_folder_is_locked(tmp_path, tiny_args, cli_in_process):
    """A second train given the --out of one in progress (it called the live run
    interrupted, and --overwrite then removed the folder under it, crashing both) is refused in one
    line, --overwrite and --resume alike; the live run, stopped, keeps its folder to resume and
    releases the lock; a lock left by a process that is gone does not count."""
    import glob
    import json as json_lib

    long = [*tiny_args, "--total-steps", "400000", "--checkpoint-every", "1"]
    out, partial = tmp_path / "run", tmp_path / ".run.partial"
    command = [sys.executable, "-m", "aac_jax.cli", "train", *long, "--out", str(out)]
    running = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 400
        while not glob.glob(str(partial / "progress" / "chunk-*")):
            assert running.poll() is None, running.stderr.read()[-2000:]
            assert time.time() < deadline
            time.sleep(0.05)
        for extra in ((), ("--overwrite",), ("--resume",)):
            line = _one_line(cli_in_process("train", *long, "--out", str(out), *extra))
            assert "is being written by a command in progress" in line and f"(pid {running.pid})" in line, extra
            assert running.poll() is None  # still running, its folder untouched
        running.send_signal(signal.SIGINT)
        assert running.wait(timeout=120) == 130, running.stderr.read()[-2000:]
    finally:
        running.kill()
    assert glob.glob(str(partial / "progress" / "chunk-*")) and not (partial / "LIVE.json").exists()
    (partial / "LIVE.json").write_text(json_lib.dumps({"pid": running.pid, "host": "another host"}))
    line = _one_line(cli_in_process("train", *long, "--out", str(out)))
    assert "an interrupted run is kept" in line  # not in progress: the lock is not of a live process here


@pytest.mark.parametrize(
    "case, says",
    [
        ("hidden_sizes=16", "hidden_sizes is one width per hidden layer, e.g. (128, 128), got int 16"),
        ("hyper=dict", "hyper must be a Hyperparameters"),
        ("config=str", "a training run takes a TrainConfig, got str 'x'"),
        ("seeds=3", "seeds is a list of seed numbers (e.g. [1, 2, 3] or range(1, 4)), got 3"),
        ("run config=str", "a training run takes a TrainConfig, got str 'x'"),
    ],
)
def test_the_python_api_refuses_wrong_types_in_one_line(case, says):
    """Each of these once raised TypeError or AttributeError from deep inside."""
    import aac_jax
    from aac_jax import TrainConfig
    from aac_jax.errors import BadInput
    from aac_jax.run import driver

    calls = {
        "hidden_sizes=16": lambda: aac_jax.make_train(TrainConfig(hidden_sizes=16)),
        "hyper=dict": lambda: aac_jax.make_train(TrainConfig(hyper={"gamma": 0.9})),
        "config=str": lambda: aac_jax.make_train("x"),
        "seeds=3": lambda: driver.run(TrainConfig(total_steps=400, eval_interval=200), seeds=3),
        "run config=str": lambda: driver.run("x", seeds=[1]),
    }
    with pytest.raises(BadInput) as refused:
        calls[case]()
    assert says in str(refused.value) and "\n" not in str(refused.value)


@pytest.mark.parametrize("value", ["AVX512", "bogus", " native"])
def test_a_cpu_isa_setting_that_is_none_is_refused_in_one_line(value, tmp_path, tiny_args):
    """These were once the AVX2 pin, silently."""
    env = {**os.environ, "AAC_JAX_CPU_ISA": value}
    done = subprocess.run([sys.executable, "-m", "aac_jax.cli", "train", *tiny_args, "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
    line = _one_line(done)
    assert f"AAC_JAX_CPU_ISA={value!r} is not a setting" in line and not (tmp_path / "r").exists()


def test_the_cpu_isa_is_recorded_and_a_resume_under_another_is_refused_naming_it(tmp_path, tiny_args):
    """The run records its instruction-set setting, and it is part of what a resume must match."""
    import glob
    import json as json_lib

    long = [*tiny_args, "--total-steps", "400000", "--checkpoint-every", "1"]
    out, partial = tmp_path / "run", tmp_path / ".run.partial"
    command = [sys.executable, "-m", "aac_jax.cli", "train", *long, "--out", str(out)]
    running = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 400
        while not glob.glob(str(partial / "progress" / "chunk-*")):
            assert running.poll() is None and time.time() < deadline
            time.sleep(0.05)
    finally:
        running.kill()
        running.wait()
    assert json_lib.loads((partial / "identity.json").read_text())["cpu_isa"] == "avx2"
    env = {**os.environ, "AAC_JAX_CPU_ISA": "native"}
    done = subprocess.run([*command, "--resume"], capture_output=True, text=True, env=env, timeout=300)
    line = _one_line(done)
    assert "started with other settings or seeds (they differ in cpu_isa)" in line


def test_sweep_spec_mistakes_say_what_is_wrong(tmp_path):
    """Messages that misled: a [train] typo named the dataclass's keyword, and an adviser list given as
    text answered with one character of it."""
    from aac_jax.errors import BadInput
    from aac_jax.run.sweep import spec as sweep

    base = SPEC.replace("SEEDS", "[1]").replace("HER", '["future"]').replace("TRAIN", "[[1, 0, 0, 0.1]]")
    typo = tmp_path / "typo.toml"
    typo.write_text(base + "[train]\ntotal_step = 400\n")
    with pytest.raises(BadInput, match=r"unknown \[train\] key\(s\) \['total_step'\]; valid keys: .*total_steps"):
        sweep.load_spec(str(typo))
    text = tmp_path / "text.toml"
    text.write_text(base.replace("eval_advisers = [[1, 0, 0, 0.1]]", 'eval_advisers = "1,0,0"'))
    with pytest.raises(BadInput, match=r"eval_advisers must be a list \(e.g. \[\[1, 0, 0, 0.1\]\]\), got '1,0,0'"):
        sweep.load_spec(str(text))


def test_plugin_errors_say_where_the_name_came_from_and_plugin_may_come_first(cli_in_process, monkeypatch):
    monkeypatch.setenv("AAC_JAX_PLUGINS", "no_such_plugin_module")
    line = _one_line(cli_in_process("envs"))
    assert "plug-in 'no_such_plugin_module' (from AAC_JAX_PLUGINS): cannot import" in line
    monkeypatch.delenv("AAC_JAX_PLUGINS")
    line = _one_line(cli_in_process("--plugin", "no_such_plugin_module", "envs"))  # before the command
    assert "plug-in 'no_such_plugin_module' (from --plugin): cannot import" in line


def test_an_env_setting_given_twice_is_recorded_once_the_last(tmp_path, cli_in_process, tiny_args):
    """Both were once recorded; on the command line the last one given now overrides, and the
    Python API refuses a config that holds one name twice."""
    import json as json_lib

    from aac_jax import TrainConfig, make_train
    from aac_jax.errors import BadInput

    out = tmp_path / "run"
    done = cli_in_process("train", *tiny_args, "--env-set", "max_steps=150", "--out", str(out))
    assert done.returncode == 0, done.stderr[-2000:]
    overrides = json_lib.loads((out / "config.json").read_text())["train_config"]["env_overrides"]
    assert overrides == [["max_steps", 150]]
    with pytest.raises(BadInput, match="each env setting is given once, got max_steps more than once"):
        make_train(TrainConfig(env_overrides=(("max_steps", 100), ("max_steps", 200))))


EDITED_PLUGIN = """
from aac_jax import envs
from aac_jax.envs.mass_spring_damper import MassSpringDamper, MassSpringDamperConfig


class EditedSpring(MassSpringDamper):
    name = "edited_spring"


envs.register("edited_spring", EditedSpring, MassSpringDamperConfig, replace=True)
"""


def test_a_plugin_edited_between_the_stop_and_the_resume_is_named(tmp_path, cli_in_process, tiny_args):
    """kill -9 after a progress checkpoint of a run of a plug-in env; the plug-in's file is edited;
    --resume is refused (the two halves would be two programs), naming the plug-in's code, and
    config.json records the code's digest."""
    import json

    from helpers import kill_train_after_checkpoint

    from aac_jax.run import checkpoint

    plugin = tmp_path / "edited_plugin.py"
    plugin.write_text(EDITED_PLUGIN)
    out, partial = tmp_path / "run", tmp_path / ".run.partial"
    args = ["--plugin", str(plugin), *tiny_args, "--env", "edited_spring", "--total-steps", "2000"]
    args += ["--checkpoint-every", "1", "--out", str(out)]
    kill_train_after_checkpoint(args, partial, cwd=tmp_path)
    recorded = json.loads((partial / "identity.json").read_text())["plugins"]["env"]
    assert recorded["source_sha256"] == checkpoint.hashlib.sha256(plugin.read_bytes()).hexdigest()
    assert recorded["origin"] == "register()"  # where it came from, as an agent's record says
    plugin.write_text(EDITED_PLUGIN + "\n# the step was changed here\n")
    done = cli_in_process("train", *args, "--resume")
    line = _one_line(done)
    assert "the code of the plug-in env (edited since the run started)" in line, line
    assert partial.is_dir() and not out.exists()  # the progress is kept for a resume with the original code
