"""The test suite's shared helpers: its one tiny config and the small one, as a module that the
fixtures (conftest.py) and the test programs (tests/programs/, run with tests/ on PYTHONPATH) import.

:data:`TINY` is the smallest run that still passes through every part of the program (warm-up,
updates, HER, evaluation), so it compiles fast; :func:`tiny_config` is it as a TrainConfig and
:data:`TINY_CLI` as ``aac-jax train`` flags, the same values both ways.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

from aac_jax import TrainConfig, make_train
from aac_jax.core.config import Hyperparameters

TINY = {
    "total_steps": 400,
    "eval_interval": 200,
    "eval_horizon": 60,
    "steady_state_window": 20,
    "learning_starts": 100,
    "buffer_size": 3000,
    "hidden_sizes": (16, 16),
    "batch_size": 16,
    "env_overrides": (("max_steps", 200),),
}
"""The tiny run's TrainConfig fields."""


def tiny_config(**changes) -> TrainConfig:
    """:data:`TINY` as a TrainConfig (one evaluation adviser: none), with ``changes`` (TrainConfig fields)."""
    base = dict(TINY, hyper=Hyperparameters(eval_advisers=((1.0, 0.0, 0.0, 0.1),)))
    return TrainConfig(**{**base, **changes})


def _flags(fields: dict) -> list[str]:
    out = []
    for name, value in fields.items():
        flag = "--" + name.replace("_", "-")
        if name == "env_overrides":
            for key, setting in value:
                out += ["--env-set", f"{key}={json.dumps(setting)}"]
        elif isinstance(value, tuple):
            out += [flag, ",".join(map(str, value))]
        else:
            out += [flag, str(value)]
    return out


TINY_CLI = _flags(TINY) + ["--no-progress"]
"""The same tiny run as ``aac-jax train`` flags."""
TRAINED_RUN_CLI = ["--env", "mass_spring_damper", "--her", "future", "--train-adviser", "1.3,0.01,0.01",
                   "--eval-adviser", "1,0,0", "--eval-adviser", "1.3,0.1,0.1", "--seeds", "2", *TINY_CLI]  # fmt: skip
"""The ``aac-jax train`` flags of the shared ``trained_run`` (conftest), but its --out."""


def _toml(fields: dict) -> str:
    def value(v):
        return (
            json.dumps([list(p) for p in v] if v and isinstance(v[0], tuple) else list(v))
            if isinstance(v, tuple)
            else json.dumps(v)
        )

    return "\n".join(f"{k} = {value(v)}" for k, v in fields.items())


TINY_TOML = _toml(TINY)
"""The same tiny run as the ``[train]`` table of a sweep spec."""

from aac_jax.core.presets import SMALL_CONFIG  # noqa: E402, F401  (shared with the experiments)


class TracedProgram:
    """A make_train program run through the CLI's one chunk loop (``run.driver.train_in_chunks``),
    with the traces of its chunk step counted.

    The whole-run ``train`` is exercised separately, in a subprocess, by test_train.py.
    """

    def __init__(self, config):
        self.traces = 0
        self.program = make_train(config)

        def counted(state, chunk):
            self.traces += 1
            return self.program.run_chunk(state, chunk)

        self._counted = self.program._replace(run_chunk=counted)

    def train(self, keys, hparams=None):
        from aac_jax.run import driver

        state, metrics, _ = driver.train_in_chunks(self._counted, keys, hparams)
        return state.agent, metrics


def cpu_load(processes=None, seconds: float = 900.0):
    """A context manager: as many CPU-bound processes as there are cores (or ``processes``), each
    ending itself after ``seconds`` and ended by its pid on exit; yields their pids."""
    import contextlib
    import os
    import subprocess
    import sys

    @contextlib.contextmanager
    def load():
        count = processes or os.cpu_count() or 1
        spin = f"import time\nend = time.monotonic() + {float(seconds)}\nwhile time.monotonic() < end:\n    pass\n"
        procs = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(count)]
        try:
            yield [p.pid for p in procs]
        finally:
            for p in procs:
                p.kill()
            for p in procs:
                p.wait()

    return load()


EXPERIMENTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "experiments")


def load_experiment(name: str):
    """``experiments/<name>.py`` loaded as a module (the scripts are not a package), registered as
    ``experiments.<name>`` so that its dataclasses (its command line) resolve their annotations."""
    import importlib.util

    qualified = f"experiments.{name}"
    spec = importlib.util.spec_from_file_location(qualified, os.path.join(EXPERIMENTS, f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[qualified] = module
    spec.loader.exec_module(module)
    return module


def experiment_main(name: str, *args) -> subprocess.CompletedProcess:
    """``experiments/<name>.py ARGS`` through its ``main`` in this process, its exit code and
    output captured as a CompletedProcess."""
    import contextlib
    import io

    module = load_experiment(name)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = module.main(list(args))
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def run_experiment(name: str, *args, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python experiments/<name>.py ARGS`` as a real subprocess, its output captured."""
    script = os.path.join(EXPERIMENTS, f"{name}.py")
    return subprocess.run([sys.executable, script, *args], capture_output=True, text=True, timeout=timeout)


def assert_page_current(name: str, page: str) -> None:
    """``experiments/<name>.py --check``, a real process, says its committed ``page`` is what it writes."""
    proc = run_experiment(name, "--check")
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    assert f"{page} is current" in proc.stdout


def note_retry(what: str) -> None:
    """Say so, in the CI log and in $AAC_JAX_RETRY_LOG (which .ci/run counts), whenever a test retries."""
    line = f"RETRIED {what}"
    print(line, file=sys.__stderr__, flush=True)  # past pytest's capture
    log = os.environ.get("AAC_JAX_RETRY_LOG")
    if log:
        with open(log, "a") as f:
            f.write(line + "\n")


def run_with_deadline(argv: list, timeout: int = 300, attempts: int = 3, **kwargs) -> subprocess.CompletedProcess:
    """Run ``argv`` as a subprocess, again (and said, see note_retry) when it does not finish in ``timeout`` s.

    XLA:CPU (jaxlib 0.10.x) now and then never completes an execution of the training
    program (docs/cpu-backend.md); a fresh process does.  Any other
    outcome is returned at once for the test to judge.
    """
    test = os.environ.get("PYTEST_CURRENT_TEST", "a fixture").split(" (")[0]
    for attempt in range(attempts):
        if attempt:
            note_retry(f"{test}: attempt {attempt + 1} of {attempts}, the last did not finish in {timeout} s")
        try:
            return subprocess.run(argv, capture_output=True, text=True, timeout=timeout, **kwargs)
        except subprocess.TimeoutExpired:
            continue
    import pytest

    pytest.fail(f"{' '.join(argv[:3])} ... did not finish in {timeout} s, {attempts} times (the XLA:CPU hang)")


PROGRAMS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "programs")


def run_script(program: str, args: list, marker: str, timeout: int = 300, **kwargs) -> str:
    """Run ``tests/programs/<program>`` in a fresh interpreter with a deadline, with tests/ on its
    PYTHONPATH (for ``helpers``); assert it printed ``marker``."""
    env = dict(kwargs.pop("env", None) or os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (os.path.dirname(PROGRAMS), env.get("PYTHONPATH")) if p)
    argv = [sys.executable, os.path.join(PROGRAMS, program), *args]
    proc = run_with_deadline(argv, timeout=timeout, env=env, **kwargs)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert marker in proc.stdout, proc.stdout[-2000:]
    return proc.stdout


def kill_train_after_checkpoint(args: list, partial, chunk: int = 0, cwd=None) -> None:
    """Run ``aac-jax train ARGS`` as a real process and kill -9 it once its partial folder holds a
    progress checkpoint of chunk ``chunk`` or later (the run must not end first)."""
    import glob
    import time

    def newest() -> int:
        found = glob.glob(os.path.join(str(partial), "progress", "chunk-*"))
        return max((int(p.rsplit("-", 1)[1]) for p in found), default=-1)

    running = subprocess.Popen([sys.executable, "-m", "aac_jax.cli", "train", *args],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=cwd)  # fmt: skip
    deadline = time.time() + 400
    while newest() < chunk:
        assert running.poll() is None, "the run ended before it could be killed"
        assert time.time() < deadline
        time.sleep(0.01)
    running.kill()
    running.wait()
