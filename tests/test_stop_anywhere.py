"""A stop at any instant of a run resumes to the files of an uninterrupted one, final writes included.

One real ``aac-jax train`` (and one ``sweep``) runs while the test freezes it with SIGSTOP every
fifth of a second of its running time and copies its output folders: a frozen process has written
exactly what a ``kill -9`` at that instant would leave on disk (its page cache survives), so each
copy is the folder a kill at that instant leaves. Twenty of those instants, evenly spaced through
the run and always including its last (the final writes), are then finished as a user would: by
the same command with ``--resume`` where an interrupted run is on disk, without it where none is,
and by nothing where the run had already published its folder. Every finished copy must hold the
very metrics of the run itself, which the pauses did not change.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from helpers import EXPERIMENTS


def _long_smoke(tmp_path, name="long", seeds="[1, 2]", filename="long.toml"):
    text = open(os.path.join(EXPERIMENTS, "smoke.toml")).read()
    text = text.replace('name = "smoke"', f'name = "{name}"').replace("total_steps = 800", "total_steps = 1200")
    text = text.replace("seeds = [1, 2]", f"seeds = {seeds}").replace('her = ["none", "future"]', 'her = ["future"]')
    text = text.replace('"claims/paper.toml"', repr(os.path.join(EXPERIMENTS, "claims", "paper.toml")))  # from tmp_path
    path = tmp_path / filename
    path.write_text(text)
    return str(path)


INSTANTS = 20
"""The kill instants finished, evenly spaced through the run."""

EVERY_S = 0.2
"""Running time between two copies of the run's folders."""

COMPARED = ("metrics.json", "eval_metrics.csv", "train_metrics.csv", "summary.txt")
"""The files a resumed run must write byte for byte as the run itself did (config.json holds clocks)."""


def _frozen(pid: int) -> bool:
    """Every thread of ``pid`` is stopped (SIGSTOP reaches them asynchronously), or has exited (a
    zombie, not yet waited for, writes nothing more either)."""
    try:
        tasks = os.listdir(f"/proc/{pid}/task")
        states = [Path(f"/proc/{pid}/task/{t}/stat").read_text().rsplit(")", 1)[1].split()[0] for t in tasks]
        return all(state in "tTZX" for state in states)
    except (FileNotFoundError, ProcessLookupError):
        return True  # gone: nothing more can be written


def _digest(folders: list) -> str:
    """What the folders hold: every path and its bytes (two equal digests finish the same way)."""
    h = hashlib.sha256()
    for folder in map(Path, folders):
        for path in sorted(folder.rglob("*")) if folder.is_dir() else ():
            h.update(str(path.relative_to(folder.parent)).encode())
            if path.is_file():
                h.update(path.read_bytes())
    return h.hexdigest()


def instants_through_a_run(argv: list, folders: list, into: Path) -> list:
    """Run ``argv``, freezing it every EVERY_S of its running time; at each instant, the digest of
    ``folders`` (what a kill then leaves) and, the first time a digest is seen, a copy of them under
    ``into``. Returns ``[(instant's copy, digest), ...]`` in order, one per instant."""
    running = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    instants, copies = [], {}
    try:
        while running.poll() is None:
            time.sleep(EVERY_S)
            os.kill(running.pid, signal.SIGSTOP)
            try:
                while not _frozen(running.pid):
                    time.sleep(0.001)
                digest = _digest(folders)
                if digest not in copies:
                    copies[digest] = into / f"state-{len(copies):03d}"
                    copies[digest].mkdir(parents=True)
                    for folder in folders:
                        if os.path.isdir(folder):
                            shutil.copytree(folder, copies[digest] / Path(folder).name, symlinks=True)
            finally:
                os.kill(running.pid, signal.SIGCONT)
            instants.append((copies[digest], digest))
        assert running.wait(timeout=600) == 0, running.stderr.read()[-3000:]
    finally:
        running.kill()
    return instants


def evenly(items: list, count: int) -> list:
    """``count`` of ``items`` evenly spaced through them, the first and last among them."""
    assert len(items) >= count, f"the run lasted only {len(items)} instants of {EVERY_S} s"
    step = (len(items) - 1) / (count - 1)
    return [items[round(i * step)] for i in range(count)]


def finish_each(instants: list, name: str, command: list, cli_in_process, reference: Path, compared=COMPARED):
    """Finish the state each instant left as a user would (each distinct state once) and compare it
    with ``reference``; the outcome of each instant."""
    outcomes = {}
    for snap, digest in instants:
        if digest in outcomes:
            continue
        out, partial = snap / name, snap / f".{name}.partial"
        if out.is_dir() and not partial.exists():
            outcomes[digest] = "published"  # the kill came after the folder was in place: nothing to redo
        else:
            resume = ["--resume"] if partial.exists() else []
            outcomes[digest] = "resumed" if resume else "started again"
            done = cli_in_process(*command, "--out", str(out), *resume)
            assert done.returncode == 0, (snap.name, done.stderr[-3000:])
            assert not partial.exists(), snap.name
        for file in compared:
            assert (out / file).read_bytes() == (reference / file).read_bytes(), (snap.name, file)
    return [outcomes[digest] for _, digest in instants]


def _middle(instants: list, interrupted) -> Path:
    """The state left by the middle instant of those where ``interrupted(state)`` holds."""
    found = [snap for snap, _ in instants if interrupted(snap)]
    return found[len(found) // 2]


def test_train_stopped_at_any_instant_resumes_to_the_same_files(tmp_path, cli_in_process, tiny_args):
    """Twenty kill instants through a train; on one interrupted state, what the user meets first: the
    partial folder says what it holds, a plain rerun is refused (the progress would be lost) and so is
    another config's --resume; the resumed clock goes on from the checkpoint's."""
    command = ["train", *tiny_args, "--total-steps", "1200", "--checkpoint-every", "1"]
    run = tmp_path / "run"
    argv = [sys.executable, "-m", "aac_jax.cli", *command, "--out", str(run)]
    instants = evenly(
        instants_through_a_run(argv, [str(tmp_path / ".run.partial"), str(run)], tmp_path / "states"), INSTANTS
    )
    probe = tmp_path / "probe"
    shutil.copytree(_middle(instants, lambda snap: (snap / ".run.partial" / "progress").is_dir()), probe)
    out, partial = probe / "run", probe / ".run.partial"
    note = (partial / "RESUME.txt").read_text()
    assert "An aac-jax train in progress, or interrupted: mass_spring_damper" in note and "--resume" in note
    refused = cli_in_process(*command, "--out", str(out))
    assert refused.returncode == 2 and "pass --resume to continue it" in refused.stderr
    refused = cli_in_process(*command, "--out", str(out), "--resume", "--seed", "7")
    assert refused.returncode == 2 and "other settings or seeds" in refused.stderr
    saved = max((partial / "progress").glob("chunk-*"), key=lambda p: int(p.name.split("-")[1]))
    saved_clock = json.loads((saved / "clock.json").read_text())

    seen = finish_each(instants, "run", command, cli_in_process, run)
    assert seen[0] == "started again" and seen.count("resumed") >= INSTANTS // 4, seen

    assert cli_in_process(*command, "--out", str(out), "--resume").returncode == 0
    assert not partial.exists() and not (out / "RESUME.txt").exists() and not (out / "progress").exists()
    record = json.loads((out / "config.json").read_text())
    assert record["resumed_from_chunk"] == len(saved_clock) > 0
    clock = record["chunk_clock_s"]  # the chunks before the checkpoint keep their times
    assert len(clock) == 6 and clock[: len(saved_clock)] == saved_clock
    assert all(b > a for a, b in zip([0.0, *clock], clock))


def test_sweep_stopped_at_any_instant_resumes_to_the_same_results(tmp_path, cli_in_process):
    """Twenty kill instants through a sweep; on one interrupted state, another spec's --resume, a
    plain rerun and a corrupt progress checkpoint are each refused in one line."""
    spec = _long_smoke(tmp_path)
    command = ["sweep", spec, "--no-progress", "--checkpoint-every", "1"]
    run = tmp_path / "run"
    argv = [sys.executable, "-m", "aac_jax.cli", *command, "--out", str(run)]
    instants = evenly(
        instants_through_a_run(argv, [str(tmp_path / ".run.partial"), str(run)], tmp_path / "states"), INSTANTS
    )
    progress = lambda snap: list((snap / ".run.partial").glob("*/progress/chunk-*"))  # noqa: E731
    probe = tmp_path / "probe"
    shutil.copytree(_middle(instants, progress), probe)
    out = probe / "run"
    other = _long_smoke(tmp_path, name="long", seeds="[1, 3]", filename="other.toml")
    refused = cli_in_process("sweep", other, "--out", str(out), "--resume")
    assert refused.returncode == 2 and "another spec or config" in refused.stderr
    refused = cli_in_process("sweep", spec, "--out", str(out))
    assert refused.returncode == 2 and "--resume" in refused.stderr
    for path in (probe / ".run.partial").glob("*/progress/chunk-*/state.npz"):
        with open(path, "r+b") as f:
            f.truncate(100)
    refused = cli_in_process(*command, "--out", str(out), "--resume")
    assert refused.returncode == 2 and "cannot be read" in refused.stderr and "Traceback" not in refused.stderr

    compared = ("mass_spring_damper/metrics.json", "mass_spring_damper/eval_metrics.csv", "results.json")
    seen = finish_each(instants, "run", command, cli_in_process, run, compared)
    assert seen[0] == "started again" and seen.count("resumed") >= INSTANTS // 4, seen
