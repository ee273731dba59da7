"""Property-based fuzzing of the input surface: CLI flags, adviser specs and sweep specs.

Every generated bad value must end in exit status 2 with one line on stderr and nothing
written, and no other exception may escape (anything but BadInput is a bug: exit 1).  The CLI
runs in-process (``aac_jax.cli.main``), so the whole fuzz takes seconds; the real entry point
is run as a subprocess in test_cli.py.
"""

from __future__ import annotations

import contextlib
import io
import math
import os

import pytest
from helpers import TINY_CLI
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aac_jax import cli
from aac_jax.advising.specs import parse_spec
from aac_jax.errors import BadInput

FUZZ = settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture], derandomize=True
)

TINY = TINY_CLI  # the test suite's one tiny run (tests/helpers.py)

not_a_number = st.sampled_from(["", "abc", "1e", "--", "0x", "one", "1,2", "[]", "None"])
non_finite = st.sampled_from(["nan", "inf", "-inf", "NaN", "1e999"])
negative = st.floats(max_value=-1e-9, min_value=-1e9, allow_nan=False).map(repr)
non_positive_int = st.integers(max_value=0, min_value=-(10**6)).map(str)


def bad_float(low=None, high=None):
    """Text that is not a number in [low, high] (None: unbounded)."""
    outside = []
    if low is not None:
        outside.append(st.floats(max_value=low, min_value=low - 1e6, exclude_max=True, allow_nan=False).map(repr))
    if high is not None:
        outside.append(st.floats(min_value=high, max_value=high + 1e6, exclude_min=True, allow_nan=False).map(repr))
    return st.one_of(not_a_number, non_finite, *outside)


BAD_TRAIN_FLAGS = {
    "--q-lr": bad_float(low=1e-300),
    "--actor-lr": st.one_of(negative, st.just("0"), non_finite),
    "--agent-hyper=alpha_lr": st.one_of(negative, not_a_number),  # an agent's own: the flag is NAME=VALUE
    "--gamma": bad_float(0.0, 1.0),
    "--tau": st.one_of(bad_float(1e-300, 1.0), st.just("0")),
    "--agent-hyper=initial_alpha": st.one_of(negative, non_finite),
    "--her-relabel-prob": bad_float(0.0, 1.0),
    "--settle-band": st.one_of(negative, st.just("0"), st.just("1.5")),
    "--agent-set=initial_log_std": st.one_of(st.just("-25"), st.just("3"), non_finite),
    "--total-steps": st.one_of(non_positive_int, not_a_number, st.just("401")),
    "--batch-size": st.one_of(non_positive_int, not_a_number),
    "--buffer-size": st.one_of(non_positive_int, st.just("10")),
    "--eval-interval": st.one_of(non_positive_int, st.just("300")),
    "--eval-horizon": st.one_of(non_positive_int, st.just("10")),
    "--learning-starts": st.one_of(st.integers(max_value=-1, min_value=-1000).map(str), not_a_number),
    "--her-k": st.one_of(non_positive_int, not_a_number),
    "--scan-unroll": non_positive_int,
    "--hidden-sizes": st.sampled_from(["0,16", "16,-1", "a,b", "16,,16", ""]),
    "--seeds": st.one_of(non_positive_int, not_a_number),
    "--her": st.sampled_from(["sometimes", "FUTURE", "", "futur"]),
    "--activation": st.sampled_from(["sigmoid", "", "ReLU"]),
    "--env": st.sampled_from(["cartpole", "nope.py:Env", "no_module_xyz:Env", ""]),
    "--env-set": st.sampled_from(["mass=-1", "no_such_field=3", "max_steps", "max_steps=0", "dt=abc"]),
    "--train-adviser": st.sampled_from(["1,2", "a,b,c", "1,0,0,-1", "nan,0,0", "pid:1,0", "adaptive:1,0"]),
    "--eval-adviser": st.sampled_from(["", "1,0,0,0", "inf,0,0", "adaptive:1,0,0,0.1,-1", "1;0;0"]),
}


def run_cli(argv, where):
    """(exit status, stderr) of ``aac-jax ARGV`` run in-process in the folder ``where``."""
    err, out = io.StringIO(), io.StringIO()
    previous = os.getcwd()
    os.chdir(where)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            code = cli.main(list(argv))
    finally:
        os.chdir(previous)
    return code, err.getvalue()


def assert_refused(code, stderr, where, argv):
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    assert code == 2, (argv, code, stderr[-2000:])
    assert len(lines) == 1, (argv, stderr[-2000:])
    assert os.listdir(where) == [], (argv, os.listdir(where))  # nothing written, not even a partial folder


@pytest.fixture()
def empty(tmp_path):
    folder = tmp_path / "cwd"
    folder.mkdir()
    return folder


@FUZZ
@given(data=st.data())
def test_bad_train_flags_end_in_one_line_and_exit_2_with_nothing_written(empty, data):
    flag = data.draw(st.sampled_from(sorted(BAD_TRAIN_FLAGS)), label="flag")
    value = data.draw(BAD_TRAIN_FLAGS[flag], label="value")
    argv = ["train", *TINY, "--out", "run", f"{flag}={value}"]
    assert_refused(*run_cli(argv, empty), empty, argv)


@FUZZ
@given(
    command=st.sampled_from(["eval", "stability", "tune", "render", "fly", "sim-vehicle"]),
    junk=st.sampled_from(["--cell=-1", "--cell=x", "--steps=0", "--episodes=-2", "--min-r2=nan", "--T=0", "--top=0",
                          "--kp=a:b", "--speed=0", "--duration=-1", "--takeoff=-3", "--takeoff=1e9", "--goal=1,2",
                          "--connect=nowhere", "--listen=udp:host", "--steps=-5", "--cell=q", "--hold=0"]),
)  # fmt: skip
def test_bad_flags_of_the_other_commands_are_refused(empty, command, junk):
    argv = [command, junk]
    if command in ("eval", "stability", "tune"):
        argv += ["--run", str(empty / "missing-run")] + (["--eval-adviser", "1,0,0"] if command == "eval" else [])
    if command == "render":
        argv += ["--out", "video.gif", "--env", "mass_spring_damper"]
    if command == "fly":
        # the command's own valid flags, none that would override the junk (a later flag wins)
        argv += (
            []
            if "goal" in junk
            else ["--goal=0,0,0", "--mode", "velocity"] + ([] if "duration" in junk else ["--duration", "1"])
        )
    if command == "sim-vehicle":
        argv += ["--duration", "0.1"] if "duration" not in junk else []
    if command == "sim-vehicle" and junk.startswith(("--cell", "--steps", "--episodes", "--min-r2", "--T", "--top", "--kp",
                                                     "--goal", "--connect", "--takeoff", "--hold")):  # fmt: skip
        argv = ["sim-vehicle", "--listen=udp:host"]  # a flag sim-vehicle does not have is refused by the parser too
    assert_refused(*run_cli(argv, empty), empty, argv)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(text=st.one_of(st.text(max_size=30), st.lists(st.floats(), max_size=7).map(lambda v: ",".join(map(repr, v)))))
def test_any_adviser_spec_text_parses_or_is_bad_input(text):
    for candidate in (text, "adaptive:" + text):
        try:
            spec = parse_spec(candidate)
        except BadInput:
            continue
        values = spec[1:] if isinstance(spec[0], str) else spec
        assert all(math.isfinite(v) for v in values), (candidate, spec)


SWEEP_BAD = st.sampled_from(
    [
        'name = "x"\nenvs = []\nseeds = [1]\n',
        'name = "x"\nenvs = ["cartpole"]\nseeds = [1]\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1, 1]\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = ["a"]\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\nher = ["maybe"]\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\ntrain_advisers = [[1, 2]]\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\neval_advisers = []\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n[train]\nq_lr = -1\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n[train]\ntotal_steps = 0\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n[train]\nno_such_field = 3\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n[train.hyper]\ngamma = 2.0\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseeds = [1]\n[env.robot_arm]\ntotal_steps = 400\n',
        'name = "x"\nenvs = ["mass_spring_damper"]\nseed = [1]\n',
        'envs = ["mass_spring_damper"]\nseeds = [1]\n',
        'name = "x"\nenvs = "mass_spring_damper"\nseeds = [1]\n',
        "name = \n",
        "\x00\x01\x02",
    ]
)


@FUZZ
@given(spec=SWEEP_BAD, tail=st.sampled_from(["", "\n# trailing comment\n"]))
def test_bad_sweep_specs_end_in_one_line_and_exit_2_with_nothing_written(empty, tmp_path, spec, tail):
    path = tmp_path / "bad.toml"
    path.write_bytes((spec + tail).encode("utf-8", "surrogatepass"))
    argv = ["sweep", str(path), "--out", "out", "--no-progress"]
    assert_refused(*run_cli(argv, empty), empty, argv)
