"""JAX's persistent compilation cache, as the entry points switch it on.

A training program takes tens of seconds to compile; its compiled form is keyed by
the program and the device, so the next run of the same command, a resumed sweep or
a rerun of the test suite load it in a fraction of that.  Nothing here runs at
import: the CLI's ``main``, the experiments and the test suite call :func:`enable`.
"""

from __future__ import annotations

import os
from typing import Optional

import jax

from aac_jax.errors import BadInput

ENV = "AAC_JAX_COMPILE_CACHE"
"""The environment variable that moves the default folder (e.g. onto a faster or a shared disk)."""


def default_dir() -> str:
    """``$AAC_JAX_COMPILE_CACHE``, else ``$XDG_CACHE_HOME/aac-jax/xla`` (``~/.cache/aac-jax/xla`` without it)."""
    if os.environ.get(ENV):
        return os.environ[ENV]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "aac-jax", "xla")


def enable(directory: Optional[str] = None) -> str:
    """Cache every compiled program that took at least a second in ``directory`` (default: default_dir())."""
    directory = os.path.abspath(directory or default_dir())
    try:
        os.makedirs(directory, exist_ok=True)
    except OSError as err:
        raise BadInput(f"cannot use {directory!r} as the compilation cache: {err.strerror or err}") from None
    jax.config.update("jax_compilation_cache_dir", directory)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return directory
