"""The built wheel installs into a fresh venv and runs: ``aac-jax envs`` and a tiny ``train``,
from outside the repository, with the wheel's own package (its envs and their XML files); and
the plug-in package of ``examples/plugin`` installs beside it, its agent, adviser kind and env
found through their entry points by ``train``, ``sweep``, ``eval``, ``stability``, ``tune`` and
``render``, with no edit to aac_jax.

The fresh venv borrows the test venv's installed dependencies through a ``.pth`` line (no
network); a ``.pth`` inside a borrowed folder is not read, so the repository's editable install
stays out, and ``aac_jax`` comes from the wheel.
"""

import json
import os
import re
import site
import subprocess
import sys
import venv
from typing import NamedTuple

import pytest
from helpers import TINY_TOML

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class FreshVenv(NamedTuple):
    python: str
    cli: str
    purelib: str
    work: str
    """A folder outside the repository to run commands in."""


def _pip(python: str, *args) -> None:
    done = subprocess.run([python, "-m", "pip", *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, (done.stdout + done.stderr)[-3000:]
    assert "deprecat" not in (done.stdout + done.stderr).lower()  # the license metadata among them


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory) -> FreshVenv:
    """A new venv with the aac-jax wheel built from this tree installed (its dependencies borrowed)."""
    base = tmp_path_factory.mktemp("fresh")
    wheels = base / "wheels"
    _pip(sys.executable, "wheel", ROOT, "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels))
    (wheel,) = wheels.glob("aac_jax-*.whl")
    env = base / "venv"
    venv.create(env, with_pip=False)  # this pip installs into it (--python): no ensurepip
    python = str(env / "bin" / "python")
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True
    ).stdout.strip()
    with open(os.path.join(purelib, "borrowed_dependencies.pth"), "w") as f:
        f.write("\n".join(site.getsitepackages()) + "\n")
    _pip(python, "install", "--no-deps", "--no-index", "-q", str(wheel))
    work = base / "elsewhere"
    work.mkdir()
    return FreshVenv(python, str(env / "bin" / "aac-jax"), purelib, str(work))


def _run(v: FreshVenv, *args, timeout=300) -> subprocess.CompletedProcess:
    done = subprocess.run([v.cli, *args], capture_output=True, text=True, cwd=v.work, timeout=timeout)
    assert done.returncode == 0, (" ".join(args), done.stderr[-3000:])
    return done


def test_the_wheel_installs_into_a_fresh_venv_and_trains(fresh_venv, tiny_args):
    v = fresh_venv
    where = subprocess.run(
        [v.python, "-c", "import aac_jax, aac_jax.envs; print(aac_jax.__file__); print(aac_jax.envs.__file__)"],
        capture_output=True,
        text=True,
        cwd=v.work,
    )
    assert where.returncode == 0, where.stderr[-3000:]
    assert all(line.startswith(v.purelib) for line in where.stdout.split()), where.stdout  # the wheel's, not the repo's
    envs = _run(v, "envs", timeout=120)
    assert all(n in envs.stdout for n in ("mass_spring_damper", "robot_arm", "quadcopter"))
    # the arguments of conftest's trained_run: the program the persistent compilation cache holds
    # by now (its key leaves out source locations, so the wheel's copy of the code hits it)
    args = ["--env", "mass_spring_damper", "--her", "future", "--train-adviser", "1.3,0.01,0.01", "--eval-adviser", "1,0,0",
            "--eval-adviser", "1.3,0.1,0.1", "--seeds", "2"]  # fmt: skip
    _run(v, "train", *args, "--out", "run", *tiny_args)
    assert all(os.path.isfile(os.path.join(v.work, "run", f)) for f in ("metrics.json", "config.json"))


PLUGIN_SPEC = """name = "plugin"
envs = ["point_line"]
algos = ["fixed_sac"]
seeds = [1, 2]
her = ["future"]
train_advisers = [[1.0, 0.0, 0.0, 0.1], ["leaky", 1.0, 0.2, 5.0]]
eval_advisers = [[1.0, 0.0, 0.0, 0.1], ["leaky", 1.0, 0.5, 2.0]]
final_evaluations = 1

[train]
{tiny}
agent_settings = [["initial_log_std", -0.5]]
hyper = {{agent_hyper = [["alpha", 0.02]]}}
"""


def test_an_installed_plugin_package_reaches_every_command(fresh_venv, tiny_args):
    """examples/plugin, pip-installed: its entry points name an agent (fixed_sac, with metrics of its
    own names), an adviser kind (leaky) and an env (point_line), and every command finds them:
    train, eval, sweep and the design commands on its run, its own kind tuned."""
    v = fresh_venv
    _pip(
        v.python,
        "install",
        "--no-deps",
        "--no-index",
        "--no-build-isolation",
        "-q",
        os.path.join(ROOT, "examples", "plugin"),
    )
    listed = _run(v, "envs", timeout=120)  # the console script itself; the rest through its cli.main
    assert "point_line: observation 2, goal 2, action 1" in listed.stdout
    spec = os.path.join(v.work, "plugin.toml")
    with open(spec, "w") as f:
        f.write(PLUGIN_SPEC.format(tiny=TINY_TOML))
    plugin = ["--env", "point_line", "--algo", "fixed_sac", "--train-adviser", "leaky:1,0.2,5",
              "--eval-adviser", "1,0,0", "--eval-adviser", "leaky:1,0.5,2", "--agent-hyper", "alpha=0.02"]  # fmt: skip
    said = _in_one_process(v, {
        "help": ["train", "--algo", "fixed_sac", "--help"],
        "train": ["train", *plugin, "--seeds", "2", "--out", "plugin_run", *tiny_args],
        "eval": ["eval", "--run", "plugin_run", "--eval-adviser", "leaky:1,1,5"],
        "sweep": ["sweep", spec, "--out", "plugin_sweep", "--no-progress"],
        "eval sweep": ["eval", "--run", "plugin_sweep", "--eval-adviser", "leaky:1,1,5"],
        "stability": ["stability", "--run", "plugin_run", "--episodes", "2", "--steps", "60", "--skip", "10"],
        "tune": ["tune", "--run", "plugin_run", "--adviser", "leaky:1,0.2,5", "--kp", "0.5:1.5:0.5", "--ki",
                 "0:0.2:0.2", "--kd", "0", "--tune-episodes", "2", "--validation-episodes", "2", "--horizon", "40",
                 "--json", "tune.json"],
        "render": ["render", "--run", "plugin_run", "--eval-adviser", "leaky:1,0.5,2", "--steps", "20", "--out",
                   "plugin.gif"],
    })  # fmt: skip
    text = " ".join(re.sub("[│╭╮╰╯─]", " ", said["help"]).split())  # tyro's boxes, unwrapped
    assert "fixed_sac's: initial_log_std (float, default 0.0)" in text and "alpha (float, default 0.05)" in text

    assert "leaky(1,0.5,tau=2)" in said["train"]
    run = os.path.join(v.work, "plugin_run")
    metrics = json.load(open(os.path.join(run, "metrics.json")))
    assert list(metrics["train"])[4:] == ["bellman_loss", "policy_loss", "q_mean", "log_prob"]  # the agent's own
    config = json.load(open(os.path.join(run, "config.json")))
    agent = dict(config["plugins"]["agent"])
    assert re.fullmatch(r"[0-9a-f]{64}", agent.pop("source_sha256") or "")  # its code's digest, for a resume
    assert agent == {"name": "fixed_sac", "module": "aac_plugin_example.agent",
                     "origin": "entry point of aac-plugin-example"}  # fmt: skip
    assert "point_line" in said["eval"] and "leaky(1,1,tau=5)" in said["eval"]

    assert "point_line, FixedSAC+HER" in said["sweep"] and "paper" not in said["sweep"].lower()
    results = json.load(open(os.path.join(v.work, "plugin_sweep", "results.json")))
    assert {r["strategy"].split(" [")[0] for r in results["rows"]} >= {"no adviser", "train + evaluate adviser"}
    assert "FixedSAC+HER, train leaky(1,0.2,tau=5)" in said["eval sweep"]

    assert "point_line, run 0" in said["stability"] and "identified error model" in said["stability"]
    assert "adviser kind leaky(1,0.2,tau=5)" in said["tune"]  # the plug-in kind's gains varied, its tau kept
    tuned = json.load(open(os.path.join(v.work, "tune.json")))
    assert tuned["adviser"][0] == "leaky" and len(tuned["kp"]) == 3 * 2 + 1  # the grid, then the baseline
    assert os.path.getsize(os.path.join(v.work, "plugin.gif")) > 0 and "wrote" in said["render"]


def _in_one_process(v: FreshVenv, commands: dict) -> dict:
    """Each ``aac-jax`` argv of ``commands`` run by the venv's ``aac_jax.cli.main`` (what the console
    script calls), in one process to spare an interpreter and JAX start-up each; every one must
    exit 0 (a --help too). Returns what each printed."""
    marker = "=== aac-jax command "
    program = (
        "import json, sys\nfrom aac_jax import cli\n"
        f"for name, argv in json.loads({json.dumps(json.dumps(commands))}).items():\n"
        f"    print({marker!r} + name, flush=True)\n"
        "    try:\n        code = cli.main(argv)\n    except SystemExit as done:\n        code = done.code\n"
        "    assert code in (0, None), (name, code)\n"
    )
    done = subprocess.run([v.python, "-c", program], capture_output=True, text=True, cwd=v.work, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    parts = done.stdout.split(marker)[1:]
    said = {part.split("\n", 1)[0]: part.split("\n", 1)[1] for part in parts}
    assert list(said) == list(commands), list(said)
    return said
