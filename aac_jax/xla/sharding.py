"""The vmapped run axis (seeds, sweep cells, gain sets) spread over devices and hosts.

Every run is independent, so the leading axis of every array of the training state is
placed on a one-axis ``jax.sharding.Mesh`` ("runs") with ``NamedSharding``: XLA's SPMD
partitioner then gives each device its share of runs and no cross-device traffic in the
hot loop.  A run count that is not a multiple of the device count is padded with copies
of the last run, and the copies are dropped from the results.

Several hosts: when the standard coordinator variables are set (``JAX_COORDINATOR_ADDRESS``,
``JAX_NUM_PROCESSES``, ``JAX_PROCESS_ID``, or a cluster JAX detects by itself, such as
SLURM), :func:`initialize_distributed` calls ``jax.distributed.initialize`` and the mesh
spans every host's devices; only process 0 writes files.
"""

from __future__ import annotations

import os
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from aac_jax.errors import BadInput

AXIS = "runs"
COORDINATOR_VARIABLES = ("JAX_COORDINATOR_ADDRESS", "JAX_NUM_PROCESSES", "JAX_PROCESS_ID")


def initialize_distributed() -> bool:
    """``jax.distributed.initialize()`` when a coordinator is configured; True if it ran."""
    if not os.environ.get("JAX_COORDINATOR_ADDRESS"):
        return False
    missing = [v for v in COORDINATOR_VARIABLES if not os.environ.get(v)]
    if missing:
        raise BadInput(
            f"JAX_COORDINATOR_ADDRESS is set but {', '.join(missing)} is not: set all of "
            f"{', '.join(COORDINATOR_VARIABLES)} for a multi-host run"
        )
    if jax.distributed.is_initialized():
        return True
    jax.distributed.initialize(
        coordinator_address=os.environ["JAX_COORDINATOR_ADDRESS"],
        num_processes=int(os.environ["JAX_NUM_PROCESSES"]),
        process_id=int(os.environ["JAX_PROCESS_ID"]),
    )
    return True


def parse_devices(text: Optional[str]):
    """``None`` (the unsharded path), ``'all'`` or a positive count, checked against the devices."""
    if text is None:
        return None
    available = jax.device_count()
    if text == "all":
        return available
    try:
        count = int(text)
    except ValueError:
        raise BadInput(f"--devices must be 'all' or a positive integer, got {text!r}") from None
    if count < 1:
        raise BadInput(f"--devices must be 'all' or a positive integer, got {text!r}")
    if count > available:
        raise BadInput(f"--devices {count}: only {available} device(s) are visible ({jax.devices()[0].platform})")
    return count


class Placement(NamedTuple):
    """Where the run axis lives: a mesh over ``count`` devices and the padded run count."""

    mesh: Mesh
    runs: int
    """The real number of runs."""
    padded: int
    """The run count after padding to a multiple of the device count."""

    @property
    def sharding(self) -> NamedSharding:
        """Leading axis split over the devices, everything else whole."""
        return NamedSharding(self.mesh, PartitionSpec(AXIS))

    @property
    def replicated(self) -> NamedSharding:
        return NamedSharding(self.mesh, PartitionSpec())


def placement(runs: int, count: int) -> Placement:
    """A mesh over the first ``count`` devices (of every host) for ``runs`` runs."""
    devices = jax.devices()[:count]
    padded = -(-runs // count) * count
    return Placement(Mesh(np.asarray(devices), (AXIS,)), runs, padded)


def pad(tree: Any, padded: int) -> Any:
    """Extend the leading axis of every leaf to ``padded`` with copies of its last entry."""

    def one(x):
        x = jnp.asarray(x)
        extra = padded - x.shape[0]
        if extra <= 0:
            return x
        return jnp.concatenate([x, jnp.repeat(x[-1:], extra, axis=0)], axis=0)

    return jax.tree.map(one, tree)


def place(tree: Any, where: Placement) -> Any:
    """Pad ``tree``'s leading axis and put it on the mesh, split along that axis."""
    return jax.device_put(pad(tree, where.padded), where.sharding)


def to_host(tree: Any, runs: Optional[int] = None) -> Any:
    """Gather a (possibly sharded, possibly multi-host) tree as NumPy, padding dropped."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        tree = multihost_utils.process_allgather(tree, tiled=True)
    tree = jax.device_get(tree)
    if runs is None:
        return tree
    return jax.tree.map(lambda x: np.asarray(x)[:runs], tree)


def is_writer() -> bool:
    """Only process 0 writes results and checkpoints."""
    return jax.process_index() == 0
