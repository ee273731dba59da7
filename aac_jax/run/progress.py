"""Progress checkpoints of a run in flight (``aac-jax train``, or one group of a sweep): the whole
batched RunnerState plus the metrics so far, so a killed run continues where it was.

``<folder>/identity.json`` records what the folder holds (the config and its env's source, the
agent and its settings, the seeds or cells: a train run's partial folder, or a sweep group's), so
a checkpoint is resumed, and a finished group skipped, only for that very run.
``<folder>/progress/chunk-<c>/`` holds ``state.npz`` (every leaf of the state after chunk ``c``;
NumPy rather than Orbax, which refuses the zero-size leaves of MJX data) and ``rows.npz`` (the
ChunkMetrics of chunks 0..c) with ``clock.json`` (their training seconds).  It is written into a temporary
sibling and renamed into place, so a kill during a write leaves the previous checkpoint
whole; older ones are removed only after the new one is in place.

:func:`prepare` gives a train its partial folder (fresh, or the interrupted one of this very
run), :class:`Kept` says what it keeps there, and :func:`differing` names what differs when a
resume is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
from typing import Any, NamedTuple, Optional

import jax
import numpy as np

from aac_jax.errors import BadInput
from aac_jax.run import outputs
from aac_jax.run.checkpoint import CheckpointError

PROGRESS = "progress"
IDENTITY = "identity.json"
CLOCK = "clock.json"
"""In a progress checkpoint: the training seconds at the end of each chunk so far."""
NOTE = "RESUME.txt"
"""A partial train folder's note of what it holds and the command that continues it."""
_NAME = re.compile(r"^chunk-(\d+)$")


def digest(identity: dict) -> str:
    """SHA-256 of an identity's canonical JSON."""
    return hashlib.sha256(json.dumps(identity, sort_keys=True).encode()).hexdigest()


def begin(env_dir: str, identity: dict) -> None:
    """Record in the folder what it holds (kept as it is when it already holds this run)."""
    os.makedirs(env_dir, exist_ok=True)
    if recorded(env_dir) != identity:
        with open(os.path.join(env_dir, IDENTITY), "w") as f:
            json.dump(identity, f, indent=2)


def recorded(env_dir: str):
    """What the folder records it holds (None when it records nothing readable)."""
    try:
        with open(os.path.join(env_dir, IDENTITY)) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _dir(env_dir: str) -> str:
    return os.path.join(env_dir, PROGRESS)


def save(env_dir: str, chunk: int, state, rows: list, clock=()) -> str:
    """Checkpoint ``state`` after ``chunk`` with the metrics ``rows`` of chunks 0..chunk and their
    ``clock`` (the training seconds at each one's end, :class:`aac_jax.run.driver.ChunkDone`)."""
    folder = _dir(env_dir)
    os.makedirs(folder, exist_ok=True)
    final = os.path.join(folder, f"chunk-{chunk}")
    tmp = os.path.join(folder, f".tmp-chunk-{chunk}")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    np.savez(os.path.join(tmp, "state.npz"), *[np.asarray(x) for x in jax.tree.leaves(jax.device_get(state))])
    stacked = jax.tree.map(lambda *xs: np.stack(xs), *rows)
    np.savez(os.path.join(tmp, "rows.npz"), *jax.tree.leaves(stacked))
    with open(os.path.join(tmp, CLOCK), "w") as f:
        json.dump([float(t) for t in clock], f)
    os.replace(tmp, final)
    for name in os.listdir(folder):
        match = _NAME.match(name)
        if match and int(match.group(1)) < chunk:
            shutil.rmtree(os.path.join(folder, name), ignore_errors=True)
    return final


def latest(env_dir: str):
    """The newest complete progress checkpoint's chunk index, or None."""
    folder = _dir(env_dir)
    if not os.path.isdir(folder):
        return None
    chunks = [int(m.group(1)) for m in map(_NAME.match, os.listdir(folder)) if m]
    return max(chunks) if chunks else None


def restore(env_dir: str, chunk: int, state_template, row_template):
    """(state, rows, clock) of ``chunk``, into the structures of the templates; CheckpointError if
    unreadable.  ``clock`` is empty for a checkpoint saved before progress checkpoints kept one."""
    path = os.path.join(_dir(env_dir), f"chunk-{chunk}")
    try:
        with np.load(os.path.join(path, "state.npz")) as saved:
            state_leaves = [saved[f"arr_{i}"] for i in range(len(saved.files))]
        with np.load(os.path.join(path, "rows.npz")) as saved:
            leaves = [saved[f"arr_{i}"] for i in range(len(saved.files))]
    except Exception as err:  # orbax, tensorstore and numpy raise many types for a damaged file
        raise CheckpointError(
            f"the progress checkpoint {path} cannot be read ({type(err).__name__}: "
            f"{str(err)[:200]}); start again with --overwrite instead of --resume"
        ) from None
    template = jax.tree.leaves(state_template)
    if len(state_leaves) != len(template) or any(
        a.shape != t.shape or a.dtype != t.dtype for a, t in zip(state_leaves, template)
    ):
        raise CheckpointError(f"the progress checkpoint {path} holds the state of another program")
    state = jax.tree.unflatten(jax.tree.structure(state_template), [jax.numpy.asarray(a) for a in state_leaves])
    treedef = jax.tree.structure(row_template)
    if len(leaves) != treedef.num_leaves or any(leaf.shape[0] != chunk + 1 for leaf in leaves):
        raise CheckpointError(f"the progress checkpoint {path} holds metrics of another program")
    stacked = jax.tree.unflatten(treedef, leaves)
    rows = [jax.tree.map(lambda x, i=i: x[i], stacked) for i in range(chunk + 1)]
    try:
        with open(os.path.join(path, CLOCK)) as f:
            clock = json.load(f)
    except (OSError, ValueError):  # saved before checkpoints kept a clock: the times are not known
        clock = []
    return state, rows, clock if isinstance(clock, list) and len(clock) == chunk + 1 else []


def clear(env_dir: str) -> None:
    shutil.rmtree(_dir(env_dir), ignore_errors=True)


def finish(folder: str) -> None:
    """Remove what only a run in flight needs (progress checkpoints, its identity and note)."""
    clear(folder)
    for name in (IDENTITY, NOTE):
        if os.path.isfile(os.path.join(folder, name)):
            os.remove(os.path.join(folder, name))


def restorer(folder: str, program):
    """A ``restore`` for ``driver.train_in_chunks``: ``(state, rows, next chunk, clock)`` from the
    newest progress checkpoint in ``folder``, placed as the driver wants it, or None when there is none."""

    def from_latest(driver):
        done = latest(folder)
        if done is None:
            return None
        host_state = driver.to_host(driver.state)
        chunk_shape = jax.eval_shape(jax.vmap(program.run_chunk, in_axes=(0, None)), host_state, 0)[1]
        host_state, rows, clock = restore(folder, done, host_state, chunk_shape)
        return driver.adopt(host_state), rows, done + 1, clock

    return from_latest


class Kept(NamedTuple):
    """Where a run in flight works (its partial output folder) and what it keeps there to resume from."""

    partial: Optional[str]
    every: Optional[int]
    """Chunks between progress checkpoints (None: none)."""
    resume: bool
    command: str
    chunks: int
    config: Any
    seeds: list

    def note(self, done: int) -> None:
        """The partial folder's RESUME.txt: what it holds, and the command that continues it."""
        if not self.partial:
            return
        from aac_jax.files import write_text

        # rewritten after every progress checkpoint: atomically, so that a kill mid-write leaves the last note whole
        write_text(
            os.path.join(self.partial, NOTE),
            f"An aac-jax train in progress, or interrupted: {self.config.env}, seeds {self.seeds[:8]}"
            f"{'...' if len(self.seeds) > 8 else ''}; {done} of {self.chunks} chunks of "
            f"{self.config.eval_interval} steps kept here"
            + (f" (a progress checkpoint every {self.every})" if self.every else " (no progress checkpoints)")
            + ".\n"
            + (f"Continue it with:\n  {resume_command(self.command)}\n" if self.every else ""),
        )


def resume_command(command: str) -> str:
    return command if " --resume" in command or command.startswith("Python") else command + " --resume"


def differing(a: dict, b: dict, prefix: str = "") -> list[str]:
    """The keys (``outer.inner`` within nested records) whose values differ between two records."""
    keys = []
    for k in sorted(set(a) | set(b)):
        x, y = a.get(k), b.get(k)
        if isinstance(x, dict) and isinstance(y, dict):
            keys += differing(x, y, f"{prefix}{k}.")
        elif x != y:
            keys.append(prefix + k)
    return keys


def explain_difference(keys: list[str]) -> list[str]:
    """Differing identity keys as a user reads them: an env file's or a plug-in's code edited since
    the run started, else the setting's own name."""
    out = []
    for key in keys:
        if key.split(".")[0] in ("env_source", "env_sources"):
            text = "the env's source file (edited since the run started)"
        elif key.startswith("plugins.") and key.endswith(".source_sha256"):
            text = f"the code of the plug-in {key.split('.')[-2]} (edited since the run started)"
        else:
            text = key
        if text not in out:
            out.append(text)
    return out


def prepare(out_dir: str, overwrite: bool, resume: bool, identity: dict) -> str:
    """A train's partial folder to work in: a fresh one, claimed, its identity written, or
    (``resume``) the interrupted one of this very run, claimed again."""
    partial = outputs.partial_dir(out_dir)
    outputs.check_not_live(partial)
    if resume:
        if not os.path.isdir(partial):
            raise BadInput(
                f"nothing to resume: no interrupted run in {partial} (for --out {out_dir}); run without --resume"
            )
        started = recorded(partial)
        if started != identity:
            if not isinstance(started, dict):
                why = "its record of what it ran is missing or damaged"
            else:
                why = f"they differ in {', '.join(explain_difference(differing(started, identity)))}"
            raise BadInput(
                f"the interrupted run in {partial} was started with other settings or seeds ({why}); resume it with "
                "the same command, or start again with --overwrite instead of --resume"
            )
        outputs.check_target(out_dir, overwrite)
        outputs.claim(partial)
        return partial
    if latest(partial) is not None and not overwrite:
        raise BadInput(
            f"an interrupted run is kept in {partial} (see its {NOTE}): pass --resume to continue it, or "
            "--overwrite to start again"
        )
    return outputs.begin(out_dir, overwrite, first_files=lambda partial: begin(partial, identity))
