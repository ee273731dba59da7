"""Shared fixtures: small shapes, and compiled programs cached for the whole session."""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import pickle
import shutil
import subprocess
import sys
from typing import NamedTuple

import pytest
from helpers import (
    SMALL_CONFIG,
    TINY_CLI,
    TRAINED_RUN_CLI,
    TracedProgram,
    load_experiment,
    run_script,
    run_with_deadline,
)

from aac_jax.xla import compile_cache, cpu_backend

cpu_backend.configure()  # the test suite is an entry point: XLA:CPU as the CLI runs it (imports start nothing)
# and, as the CLI does, it keeps what it compiles: a rerun loads it (docs/cli.md).  The programs it
# starts (README blocks run as pasted, tests/programs/, experiments) get the same folder through
# JAX's own variable; the CLI's subprocesses enable the same default folder themselves.
os.environ["JAX_COMPILATION_CACHE_DIR"] = compile_cache.enable()


@pytest.fixture(scope="session")
def small_program():
    return TracedProgram(SMALL_CONFIG)


class TrainedRun(NamedTuple):
    agent: object
    """The final agent states (SMALL_CONFIG's agent, SAC), leading axis = the 3 seeds (NumPy arrays)."""
    metrics: object
    """ChunkMetrics, axes (seeds, chunks, ...)."""
    traces: int
    """How many times the chunk step was traced over the whole run."""


def fill_once(folder: pathlib.Path, make) -> pathlib.Path:
    """``folder``, filled by ``make(folder)`` unless a ``.done`` mark says it already is; a lock
    file beside it serialises the processes that want it (xdist workers, the two passes)."""
    import fcntl

    with open(folder.parent / f"{folder.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (folder / ".done").exists():
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir()
            make(folder)
            (folder / ".done").touch()
    return folder


def once_per_run(tmp_path_factory, name: str, make) -> pathlib.Path:
    """The folder ``name``, filled once per test run and shared by every xdist worker (session
    fixtures are per worker, so each worker would otherwise train the same run again)."""
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base  # one run's, never older runs'
    return fill_once(shared / f"shared-{name}", make)


def source_digest() -> str:
    """SHA-256 of the package's source (aac_jax/ and envs/, Python and MJCF): a key that changes with the code."""
    import hashlib

    root = pathlib.Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted([*root.glob("aac_jax/**/*.py"), *root.glob("envs/*.py"), *root.glob("envs/*.xml")]):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()[:16]


def once_per_source(pytestconfig, name: str, key: list, make) -> pathlib.Path:
    """A folder filled once for this source tree and ``key``, kept in pytest's cache so that the
    realtime pass of ``make test`` reuses what the first pass made."""
    import hashlib

    tag = hashlib.sha256(json.dumps([source_digest(), key]).encode()).hexdigest()[:16]
    return fill_once(pathlib.Path(pytestconfig.cache.mkdir(f"aac-jax-{name}-{tag}")), make)


@pytest.fixture(scope="session")
def across_passes(pytestconfig):
    """``make(name, key, make)``: :func:`once_per_source` for this session's config."""
    return lambda name, key, make: once_per_source(pytestconfig, name, key, make)


def _cli_once(tmp_path_factory, name: str, run) -> tuple:
    """``(output folder, CompletedProcess)`` of a CLI run made once per test run (see once_per_run)."""

    def make(folder):
        proc = run(folder / "out")
        assert proc.returncode == 0, proc.stderr[-3000:]
        (folder / "proc.json").write_text(json.dumps([proc.args, proc.returncode, proc.stdout, proc.stderr]))

    folder = once_per_run(tmp_path_factory, name, make)
    args, code, stdout, stderr = json.loads((folder / "proc.json").read_text())
    return folder / "out", subprocess.CompletedProcess(args, code, stdout, stderr)


@pytest.fixture(scope="session")
def small_run(tmp_path_factory):
    """SMALL_CONFIG trained once on 3 seeds (7, 8, 9), as the CLI runs it, for every test that needs a policy.

    It trains in a subprocess with a deadline (see run_with_deadline), once per test run.
    """
    folder = once_per_run(
        tmp_path_factory,
        "small_run",
        lambda f: run_script("small_run.py", [str(f / "run.pkl")], "trained", timeout=420),
    )
    with open(folder / "run.pkl", "rb") as f:
        return TrainedRun(*pickle.load(f))


def _cli(*args, cwd=None, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "aac_jax.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=timeout
    )


@pytest.fixture(scope="session")
def experiment():
    """Load an experiment script by name: see helpers.load_experiment."""
    return load_experiment


@pytest.fixture(scope="session")
def cli():
    """Run the aac-jax command line as a real subprocess."""
    return _cli


def _cli_in_process(*args) -> subprocess.CompletedProcess:
    """``aac-jax ARGS`` through the CLI's own ``main`` in this process, its output captured: for
    input refused before any work, where a real process would only add an interpreter and JAX
    start per case (each command keeps real-subprocess tests too).  A command that compiles gets
    ``--no-compile-cache``: the suite's own cache (switched on above) stays the one in use."""
    import io

    from aac_jax import cli as cli_lib

    argv = list(args)
    if argv and argv[0] in cli_lib.commands() and hasattr(cli_lib.commands()[argv[0]], "enable_cache"):
        argv.append("--no-compile-cache")
    out, err = io.StringIO(), io.StringIO()
    display = {name: os.environ.get(name) for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = cli_lib.main(argv)
    finally:  # `render` sets MUJOCO_GL for its own process; the suite's later subprocesses must not inherit it
        for name, value in display.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
    return subprocess.CompletedProcess(["aac-jax", *argv], code, out.getvalue(), err.getvalue())


@pytest.fixture(scope="session")
def cli_in_process():
    """Run the aac-jax command line in this process: see _cli_in_process."""
    return _cli_in_process


@pytest.fixture(scope="session")
def tiny_args():
    return list(TINY_CLI)


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """A tiny 2-seed run written by the CLI, shared by the CLI and render tests (once per test
    run; tests copy it before writing into it)."""

    def run(out):
        args = ["train", *TRAINED_RUN_CLI, "--out", str(out), "--overwrite"]
        return run_with_deadline([sys.executable, "-m", "aac_jax.cli", *args], timeout=240)

    return _cli_once(tmp_path_factory, "trained_run", run)


def _sweep_once(tmp_path_factory, spec: str) -> tuple:
    """experiments/<spec>.toml swept once per test run by the CLI (one device): ``(out_dir, process)``."""
    specs = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "experiments")
    return _cli_once(
        tmp_path_factory,
        f"{spec}_run",
        lambda out: _cli("sweep", os.path.join(specs, spec), "--out", str(out), "--no-progress", timeout=600),
    )


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """experiments/smoke.toml (the CI sweep), swept once: ``(out_dir, process)``."""
    return _sweep_once(tmp_path_factory, "smoke")


@pytest.fixture(scope="session")
def smoke_b_run(tmp_path_factory):
    """experiments/smoke_b.toml (the CI sweep on seeds 3, 4), swept once: ``(out_dir, process)``."""
    return _sweep_once(tmp_path_factory, "smoke_b")


HEAVY_FIRST = ("test_stop_anywhere.py", "test_sweep.py", "test_cli.py", "test_sharding.py", "test_bench.py", "test_refusals.py",
               "test_readme.py", "test_train.py", "test_wheel.py", "test_stability.py", "test_registry.py")  # fmt: skip
"""The slowest files of the parallel pass (pytest --durations=0, 40 to 110 s each), handed out first:
`make test` gives each worker whole files in collection order, and one of these last kept one
worker busy for a minute after the other had finished (640 s against 584)."""


def pytest_collection_modifyitems(config, items):
    """Flights against the real-time sim vehicle are marked ``realtime``: `make test` flies them one
    after another beside the parallel pass (they hold with every core busy: the load test, and
    results/deploy/realtime_under_load.json), all but the load test, whose busy processes beside the
    pass slowed it by more than the flights saved (907 s against 681 + 170): it flies alone after.
    Two flights at once took longer than one after another (177 s against 171).
    The heaviest files come first, each file's tests in their own order."""
    for item in items:
        if "vehicle" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.realtime)
    rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(HEAVY_FIRST)))  # stable: the rest keep their order
