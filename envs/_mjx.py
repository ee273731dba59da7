"""MJX, imported on first use and quietly.

Quietly: mujoco.mjx prints to stdout when the optional warp backend is absent, which would
corrupt the JSON that `aac-jax envs --json` writes.  On first use: its import (trimesh, scipy,
networkx) takes over a second, and the closed-form paper envs step without it, so a command
that never builds an MJX model (a mass-spring-damper run, `--help`, a refused input) skips it.
"""

import contextlib
import functools
import importlib
import io


@functools.cache
def load():
    """The ``mujoco.mjx`` module."""
    with contextlib.redirect_stdout(io.StringIO()):
        return importlib.import_module("mujoco.mjx")
