"""The roofline of one learner update: what it must compute, move and launch, and the device's
ceilings for each, so a measured update rate can be set against the bound that stops it.

* :func:`update_cost` counts, from the shapes of a program's agent state and of one sampled
  minibatch, the matmul FLOPs of one SAC/TD3-style update, the bytes that must move through
  device memory (parameters, optimiser moments and gradients read and written, the target copies'
  Polyak pass, the rows gathered from the replay buffer and written as the batch), and takes the
  kernel launches of one update from the compiled program (``aac_jax.bench.hlo_count``).  XLA's own
  cost analysis is no substitute for the byte count: it charges every gather the whole replay
  buffer it indexes.
* :func:`device_ceilings` measures the device: copy bandwidth (bytes read plus written by a large
  elementwise pass), matmul throughput (float32 and bfloat16), and the time a launch costs in a
  scan body of small dependent kernels (what a one-seed update is made of).

The counts are the fewest bytes a perfect implementation moves: activations and temporaries are
left out, so a measured time below the memory bound would mean the count is wrong.
"""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

F32 = 4


class UpdateCost(NamedTuple):
    """What one update of one run must do (multiply by the runs of a batch)."""

    flops: float
    """Matmul floating-point operations (multiply and add counted apart)."""
    bytes: float
    """Bytes that must move through device memory."""
    parameters: int
    """Learnt parameters (actor and critics, targets excluded)."""
    breakdown: dict
    """Bytes by part: optimiser, target copies, gradients, replay gather and batch."""


def _layer_sizes(params) -> list[tuple[int, int, int]]:
    """``(stack, in, out)`` of each dense kernel of a Flax params tree (stack: the twin critics' 2, else 1)."""
    sizes = []
    for path, leaf in jax.tree_util.tree_flatten_with_path(params)[0]:
        if str(getattr(path[-1], "key", path[-1])) != "kernel":
            continue
        shape = tuple(leaf.shape)
        sizes.append((1, *shape) if len(shape) == 2 else shape)
    return sizes


def _dense_flops(sizes, rows: int) -> float:
    """Forward FLOPs of a stack of dense layers on ``rows`` inputs."""
    return float(sum(2.0 * stack * rows * n_in * n_out for stack, n_in, n_out in sizes))


def _count(tree) -> int:
    return int(sum(np.prod(leaf.shape) for leaf in jax.tree.leaves(tree)))


def update_cost(program) -> UpdateCost:
    """The counts of one update of ``program``'s agent (a SAC- or TD3-style actor-critic), from shapes."""
    config = program.config
    keys = jax.ShapeDtypeStruct((2,), jnp.uint32)
    state = jax.eval_shape(program.init, keys)
    agent = state.agent
    actor = agent.actor_params
    critic = agent.critic_params
    batch = config.batch_size
    actor_sizes, critic_sizes = _layer_sizes(actor), _layer_sizes(critic)
    # actor: one pass over [s'; s] forward and its backward (about twice the forward);
    # critics: the target's forward on s', the regression's forward and backward on s, and the
    # actor objective's forward with the gradient to its action input (about twice the forward)
    flops = 3 * _dense_flops(actor_sizes, 2 * batch)
    flops += _dense_flops(critic_sizes, batch) * (1 + 3 + 2)
    n_actor, n_critic = _count(actor), _count(critic)
    learnt = n_actor + n_critic
    row = int(state.buffer.rows.shape[-1])
    parts = {
        # Adam: read the gradient, both moments and the parameter; write both moments and the parameter
        "optimiser": 7 * F32 * learnt,
        # Polyak: read the target and the new parameter, write the target
        "target copies": 3 * F32 * n_critic,
        # the backward pass writes each gradient once
        "gradients": F32 * learnt,
        # the sampled rows and the relabelled goals' rows read, the batch written
        "replay gather and batch": F32 * batch * row * 3,
    }
    return UpdateCost(float(flops), float(sum(parts.values())), learnt, parts)


def _median_time(fn, *args, repeats: int = 10) -> float:
    jax.block_until_ready(fn(*args))  # compile and warm up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def copy_bandwidth(gib: float = 1.0) -> float:
    """Bytes per second of a large elementwise pass (each byte read once and written once)."""
    n = int(gib * 2**30 / F32)
    x = jax.random.normal(jax.random.PRNGKey(0), (n,), jnp.float32)
    seconds = _median_time(jax.jit(lambda v: v * 1.0001 + 0.5), x)
    return 2 * n * F32 / seconds


def matmul_rate(n: int = 8192, dtype=jnp.float32) -> float:
    """FLOP/s of an n x n x n matrix product on random data."""
    a = jax.random.normal(jax.random.PRNGKey(1), (n, n), jnp.float32).astype(dtype)
    b = jax.random.normal(jax.random.PRNGKey(2), (n, n), jnp.float32).astype(dtype)
    seconds = _median_time(jax.jit(lambda x, y: x @ y), a, b)
    return 2.0 * n**3 / seconds


def launch_time(ops: int = 32, iterations: int = 1000) -> dict:
    """Seconds per kernel of a scan whose body is ``ops`` small dependent matrix products (each a
    library call of its own, which XLA cannot fuse): the one-seed regime, where launches bound."""
    from aac_jax.bench import hlo_count

    w = jax.random.normal(jax.random.PRNGKey(3), (ops, 32, 32), jnp.float32) * 0.1

    def body(x, _):
        for i in range(ops):
            x = jnp.tanh(w[i] @ x)
        return x, None

    run = jax.jit(lambda x: jax.lax.scan(body, x, None, length=iterations)[0])
    x = jnp.ones((32, 32), jnp.float32)
    kernels = hlo_count.kernels_per_iteration(run.lower(x).compile().as_text(), iterations).total
    seconds = _median_time(run, x, repeats=5)
    return {"kernels_per_iteration": kernels, "seconds_per_kernel": seconds / iterations / max(kernels, 1)}


def device_ceilings() -> dict:
    """The device's measured ceilings (see the module docstring); on a CPU with smaller operands
    (a 64 MiB copy, 2048-wide products), which still leave its caches and keep the call short."""
    gpu = jax.devices()[0].platform != "cpu"
    gib, n = (1.0, 8192) if gpu else (1 / 16, 2048)
    return {
        "copy_bytes_per_s": copy_bandwidth(gib),
        "copy_gib": gib,
        "matmul_flops_per_s_float32": matmul_rate(n, jnp.float32),
        "matmul_flops_per_s_bfloat16": matmul_rate(n, jnp.bfloat16),
        "matmul_n": n,
        "launch": launch_time(),
        "device": str(jax.devices()[0].device_kind),
    }


def bounds(cost: UpdateCost, runs: int, kernels: int, ceilings: dict) -> dict:
    """Seconds per update of ``runs`` runs under each ceiling: launches (kernels x the launch time,
    whatever the batch), memory (the bytes of every run) and compute (their FLOPs, float32)."""
    launch = kernels * ceilings["launch"]["seconds_per_kernel"]
    memory = runs * cost.bytes / ceilings["copy_bytes_per_s"]
    compute = runs * cost.flops / ceilings["matmul_flops_per_s_float32"]
    return {"launch_s": launch, "memory_s": memory, "compute_s": compute, "bound_s": max(launch, memory, compute)}


def reached(bound: dict, measured_s: float) -> dict[str, Any]:
    """The fraction of each bound a measured time per update reaches (1.0: at the bound)."""
    return {name[:-2]: bound[name] / measured_s for name in ("launch_s", "memory_s", "compute_s", "bound_s")}


def xla_update_cost(program, runs: int = 1) -> dict:
    """XLA's own cost analysis of ``runs`` vmapped updates of ``program`` (a cross-check of
    :func:`update_cost`: build the program with a small buffer, since XLA charges each gather its
    whole operand).  Its "bytes accessed" counts every fusion's operands and results, so it bounds
    the bytes that must move from above."""
    state = jax.eval_shape(jax.vmap(program.init), jax.ShapeDtypeStruct((runs, 2), jnp.uint32))
    keys = jax.ShapeDtypeStruct((runs, 2), jnp.uint32)
    inserted = jax.ShapeDtypeStruct((), jnp.int32)
    update = jax.jit(jax.vmap(program.update, in_axes=(0, 0, None)))
    analysis = update.lower(state, keys, inserted).compile().cost_analysis()
    if isinstance(analysis, (list, tuple)):  # older JAX: one dict per computation
        analysis = analysis[0] if analysis else {}
    return {
        "flops": float(analysis.get("flops", float("nan"))),
        "bytes": float(analysis.get("bytes accessed", float("nan"))),
    }
