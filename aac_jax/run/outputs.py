"""The one atomic output directory of every command that writes one (train, sweep).

Work happens in ``.<name>.partial`` beside ``<name>``; ``publish`` renames it into place at
the end, so a failed or interrupted command never leaves a half-written ``<name>``.  The
partial folder's name is fixed, so an interrupted sweep can be found again (``--resume``).
"""

from __future__ import annotations

import os
import shutil


def partial_dir(out_dir: str) -> str:
    """Where the output in flight lives until it is renamed to ``out_dir``."""
    out_dir = os.path.abspath(out_dir)
    return os.path.join(os.path.dirname(out_dir), "." + os.path.basename(out_dir) + ".partial")


def check_target(out_dir: str, overwrite: bool) -> None:
    """Refuse, before any work, an ``out_dir`` that is a file or a non-empty folder (unless ``overwrite``)."""
    out_dir = os.path.abspath(out_dir)
    if os.path.exists(out_dir):
        if not os.path.isdir(out_dir):
            raise ValueError(f"output path {out_dir!r} exists and is not a directory")
        if os.listdir(out_dir) and not overwrite:
            raise ValueError(f"output directory {out_dir!r} is not empty (pass --overwrite to replace it)")


def fresh_partial(out_dir: str) -> str:
    """An empty partial folder for ``out_dir`` (any earlier one is removed)."""
    partial = partial_dir(out_dir)
    shutil.rmtree(partial, ignore_errors=True)
    try:
        os.makedirs(partial)
    except OSError as err:
        raise ValueError(f"cannot write output directory {os.path.abspath(out_dir)!r}: {err.strerror or err}") from None
    return partial


def begin(out_dir: str, overwrite: bool = False) -> str:
    """Check ``out_dir`` and return a fresh partial folder to write into."""
    check_target(out_dir, overwrite)
    return fresh_partial(out_dir)


def publish(partial: str, out_dir: str) -> str:
    """Rename the finished ``partial`` to ``out_dir`` (replacing what was there) and return its path."""
    out_dir = os.path.abspath(out_dir)
    if os.path.isdir(out_dir):
        shutil.rmtree(out_dir)
    os.replace(partial, out_dir)
    return out_dir


def discard(partial: str) -> None:
    """Remove the partial folder of a command that failed."""
    shutil.rmtree(partial, ignore_errors=True)
