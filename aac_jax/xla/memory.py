"""Whether a training program fits the device: its carried state counted from shapes before it
compiles, and XLA's own count of the compiled chunk's working memory before it runs. A run
that cannot fit is refused in one line, naming what to lower, instead of failing minutes in."""

from __future__ import annotations

import os
from typing import Optional

import jax
import numpy as np

from aac_jax.errors import BadInput

MEMORY_FRACTION = 0.8
"""Of the device's memory, what the batched training state may take (the rest: XLA's scratch)."""


def state_bytes(program, runs: int) -> int:
    """Bytes of the batched RunnerState of ``runs`` runs (replay buffers included), from shapes only."""
    keys = jax.ShapeDtypeStruct((runs, 2), np.uint32)
    shapes = jax.eval_shape(jax.vmap(program.init), keys)
    return int(sum(np.prod(x.shape) * x.dtype.itemsize for x in jax.tree.leaves(shapes)))


def memory_limit() -> Optional[int]:
    """What the default device can hold: its reported limit, or the host's RAM for the CPU."""
    device = jax.devices()[0]
    try:
        stats = device.memory_stats() or {}
    except Exception:
        stats = {}
    if stats.get("bytes_limit"):
        return int(stats["bytes_limit"])
    if device.platform == "cpu" and hasattr(os, "sysconf"):
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    return None


def check_memory(program, runs: int, what: str, unit: str, advice: str, limit: Optional[int] = None) -> int:
    """Refuse, before anything compiles, ``runs`` runs whose state would not fit on one device.

    Returns the estimate in bytes; the error gives it, the limit, how many ``unit`` fit and ``advice``.
    """
    need = state_bytes(program, runs)
    limit = memory_limit() if limit is None else limit
    if limit and need > MEMORY_FRACTION * limit:
        fit = max(int(MEMORY_FRACTION * limit // (need / runs)), 0)
        raise BadInput(
            f"{what}: {runs} {unit} need about {need / 2**30:.1f} GiB of state (replay buffers included), more "
            f"than {MEMORY_FRACTION:.0%} of the device's {limit / 2**30:.1f} GiB; about {fit} {unit} fit: {advice}"
        )
    return need


def check_program_memory(compiled, what: str, limit: Optional[int] = None) -> None:
    """Refuse, before it runs, a compiled chunk whose working memory would not fit the device: XLA's
    own count of what it holds at once (its temporaries, arguments and outputs), which grows with
    every size setting (the evaluation's horizon, the minibatch) where :func:`check_memory` counts the
    carried state alone."""
    try:
        stats = compiled.memory_analysis()
    except Exception:  # a backend without the analysis: nothing to check against
        return
    if stats is None:
        return
    need = stats.temp_size_in_bytes + stats.argument_size_in_bytes + stats.output_size_in_bytes
    need -= stats.alias_size_in_bytes
    limit = memory_limit() if limit is None else limit
    if limit and need > MEMORY_FRACTION * limit:
        raise BadInput(
            f"{what}: the compiled training chunk needs about {need / 2**30:.1f} GiB of device memory at once (XLA's "
            f"count: the state, the chunk's metrics and its temporaries), more than {MEMORY_FRACTION:.0%} of the "
            f"device's {limit / 2**30:.1f} GiB: lower the sizes that scale it (--eval-horizon, --batch-size, "
            "--num-envs, the seeds)"
        )
