"""Training speed at the paper's settings, with Brax's SAC measured beside ours on the same device.

Mass-spring-damper, SAC+HER future, UTD 1, batch 64, a 1e6-transition buffer per
seed (reduced where the batch would not fit, and flagged) and an evaluation of 3
advisers x 3 goals x 1000 steps after every 1000 steps (the paper's per-episode
evaluation).  Four parts, all in one process so they share one device:

* ``ours``: for each seed count, compile time, then the steady-state time of whole
  1000-step chunks (the last ones of the 52-chunk schedule), env steps/s and
  gradient updates/s per seed and in aggregate, and peak device memory;
* ``brax``: ``brax.training.agents.sac.train`` on the same env (an adapter exposes
  our env through Brax's ``Env`` API), 1 env, UTD 1, batch 64, the same
  network widths and discount; steady-state env steps/s from its later epochs;
* ``grid``: the paper's whole mass-spring-damper grid (HER none/future x the
  naive/PID1/PID2 training advisers x 5 seeds, 52 episodes, 3 evaluation advisers
  after every episode) as a user runs it: build, compile and train, end to end;
* ``floor``: one bare SAC update (sample + critic/actor/alpha steps), for the
  bound on what a training step can cost.

    python experiments/bench.py --out results/bench_gpu.json             # the GPU run
    python experiments/bench.py --seeds 1 --brax-steps 3000 --no-grid    # a CPU check
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import math
import os
import platform
import re
import sys
import time
from typing import Annotated, Optional

import jax
import jax.numpy as jnp
import numpy as np
import tyro

from aac_jax import Hyperparameters, TrainConfig, make_train, stack_hparams, traced_hparams
from aac_jax import envs as envs_lib
from aac_jax.bench import hlo_count, roofline
from aac_jax.bench import timing as benchmark
from aac_jax.cli import parse_script, script_error
from aac_jax.core import config as config_lib
from aac_jax.core.presets import BENCH_EVAL_ADVISERS
from aac_jax.files import read_json, write_json
from aac_jax.run import driver as runner
from aac_jax.xla import compile_cache, cpu_backend, memory, sharding

EVAL_ADVISERS = BENCH_EVAL_ADVISERS
TRAIN_ADVISERS = ((1.0, 0.0, 0.0, 0.1), (1.3, 0.0, 0.0, 0.1), (1.3, 0.01, 0.01, 0.1))  # naive, PID1, PID2


def device_info() -> dict:
    device = jax.devices()[0]
    stats = _memory_stats()
    return {
        "platform": device.platform,
        "device_kind": device.device_kind,
        "memory_limit_bytes": stats.get("bytes_limit"),
        "jax": jax.__version__,
        "host": platform.platform(),
        "cpu_count": os.cpu_count(),
        "cpu": cpu_backend.cpu_model(),  # on a CPU backend, which one: its rates are that CPU's
    }


def _memory_stats() -> dict:
    try:
        return jax.devices()[0].memory_stats() or {}
    except Exception:  # CPU backends may not report
        return {}


def fitting_buffer(config: TrainConfig, seeds: int, limit) -> tuple[int, bool]:
    """The largest buffer <= config.buffer_size (a multiple of 1000 and of num_envs) whose state the
    driver lets fit (``memory.MEMORY_FRACTION`` of ``limit``, by the driver's own estimate ``memory.state_bytes``)."""
    if not limit:
        return config.buffer_size, False
    lanes = config.num_envs
    sizes = (2048 * lanes, 3072 * lanes)  # per-lane rings longer than an episode
    small, large = (memory.state_bytes(make_train(dataclasses.replace(config, buffer_size=n)), 1) for n in sizes)
    per_row = (large - small) / (sizes[1] - sizes[0])
    fixed = small - sizes[0] * per_row
    budget = memory.MEMORY_FRACTION * limit / seeds - fixed
    step = math.lcm(1000, lanes)
    size = min(config.buffer_size, int(budget // per_row) // step * step)
    if size <= config.total_steps:
        size = max(size, 0)
    return size, size < config.buffer_size


def kernel_count(compiled, trip_count: int) -> dict:
    """Kernel launches of the optimised HLO (a static proxy): per training step, and in the whole chunk."""
    text = compiled.as_text() or ""
    count = lambda op: len(re.findall(rf"[ )]{op}\(", text))  # noqa: E731
    try:
        per_step = hlo_count.kernels_per_iteration(text, trip_count)
    except ValueError:  # the loop was not annotated with its trip count
        per_step = hlo_count.KernelCount(-1, -1, -1)
    chunk = hlo_count.kernels_of_program(text)
    return {
        "fusions": count("fusion"),
        "custom_calls": count("custom-call"),
        "whiles": count("while"),
        "conditionals": count("conditional"),
        "hlo_lines": text.count("\n"),
        "per_step": per_step._asdict() | {"total": per_step.total},
        "per_chunk": chunk._asdict() | {"total": chunk.total},
    }


def bench_ours(
    seeds: int,
    timed_chunks: int,
    limit,
    unroll: int = 1,
    devices=None,
    changes: tuple = (),
    variant: str = "default",
) -> dict:
    """Ours at ``seeds`` seeds, through ``runner.start_chunks`` as the CLI runs it (metrics fetched
    every chunk), unsharded (``devices=None``) or over ``devices`` devices.
    ``changes``: TrainConfig fields ((name, value), ...) that differ from the default (``variant`` names them)."""
    base = TrainConfig(total_steps=52_000, scan_unroll=unroll, hyper=Hyperparameters(eval_advisers=EVAL_ADVISERS))
    base = dataclasses.replace(base, **dict(changes))
    buffer_size, reduced = fitting_buffer(base, seeds, limit)
    if buffer_size <= 2000 or buffer_size // base.num_envs <= 1000:
        return {
            "seeds": seeds,
            "skipped": f"does not fit: even a 2000-row buffer per seed exceeds "
            f"{memory.MEMORY_FRACTION:.0%} of {limit / 2**30:.1f} GiB",
        }
    config = dataclasses.replace(base, buffer_size=buffer_size - buffer_size % base.num_envs)
    program = make_train(config)
    keys = jax.random.split(jax.random.PRNGKey(0), seeds)
    t0 = time.perf_counter()
    chunks = runner.start_chunks(program, keys, devices=devices)  # the one driver, as the CLI runs it
    kernels = kernel_count(chunks.compiled, config.eval_interval)
    compile_s = time.perf_counter() - t0
    state, metrics, times = benchmark.time_chunks(chunks, program.num_chunks, timed_chunks)
    peak = _memory_stats().get("peak_bytes_in_use")
    return {
        "seeds": seeds,
        "variant": variant,
        "changes": dict(changes),
        "path": "driver, unsharded" if devices is None else f"driver, sharded over {devices} device(s)",
        "scan_unroll": unroll,
        "lockstep": config_lib.lockstep_evaluation(config),
        "hlo": kernels,
        "buffer_size_per_seed": buffer_size,
        "buffer_reduced": reduced,
        "state_bytes": memory.state_bytes(program, seeds),
        "compile_s": compile_s,
        **benchmark.chunk_rates(times, config, seeds),
        "peak_bytes_in_use": peak,
        "final_sse_no_adviser": float(np.mean(np.asarray(metrics.eval.steady_state_error)[:, 0])),
    }


def bench_floor(seeds: int, repeats: int = 1000, changes: tuple = (), variant: str = "default") -> dict:
    """A scan of bare learner updates (HER sample + critic, actor and alpha steps): a training step's floor."""
    config = TrainConfig(total_steps=52_000, buffer_size=60_000, hyper=Hyperparameters(eval_advisers=EVAL_ADVISERS))
    config = dataclasses.replace(config, **dict(changes))
    program = make_train(config)
    driver = runner.start_chunks(program, jax.random.split(jax.random.PRNGKey(0), seeds))
    state, _ = driver.step(driver.state, 0)  # 1000 rows to sample from

    def many(st, key):
        def body(s, k):
            return program.update(s, k, 1000), None

        return jax.lax.scan(body, st, jax.random.split(key, repeats))[0]

    run = jax.jit(jax.vmap(many), donate_argnums=0)
    keys = jax.random.split(jax.random.PRNGKey(1), seeds)
    try:
        kernels = hlo_count.kernels_per_iteration(run.lower(state, keys).compile().as_text(), repeats)
    except ValueError:
        kernels = hlo_count.KernelCount(-1, -1, -1)
    state = run(state, keys)  # compile + warm-up
    jax.block_until_ready(state)
    t = time.perf_counter()
    state = run(state, keys)
    jax.block_until_ready(state)
    seconds = time.perf_counter() - t
    return {
        "seeds": seeds,
        "variant": variant,
        "changes": dict(changes),
        "update_cost": roofline.update_cost(program)._asdict(),
        "updates_per_s_per_seed": repeats / seconds,
        "updates_per_s_aggregate": repeats * seeds / seconds,
        "kernels_per_update": kernels._asdict() | {"total": kernels.total},
    }


# ---- Brax's SAC on the same env -------------------------------------------------------------


def _shim_device_put_replicated():
    """Brax 0.14.2's trainers call jax.device_put_replicated, which JAX 0.10 removed."""
    if hasattr(jax, "device_put_replicated"):
        return

    def device_put_replicated(x, devices):
        return jax.tree.map(
            lambda a: (
                jax.device_put_sharded([a] * len(devices), devices)
                if hasattr(jax, "device_put_sharded")
                else jnp.stack([a] * len(devices))
            ),
            x,
        )

    jax.device_put_replicated = device_put_replicated


def brax_env(name: str = "mass_spring_damper"):
    """Our goal env through Brax's ``Env`` API: obs = [s, g_a, g_a - g_d], the env's own reward."""
    from brax.envs.base import Env, State

    goal_env = envs_lib.make(name)

    def flat(s):
        o = s.obs
        return jnp.concatenate([o.observation, o.achieved_goal, o.achieved_goal - o.desired_goal])

    class BraxGoalEnv(Env):
        def reset(self, rng):
            s = goal_env.reset(rng)
            zero = jnp.zeros((), jnp.float32)
            return State(pipeline_state=s, obs=flat(s), reward=zero, done=zero, metrics={}, info={})

        def step(self, state, action):
            s = goal_env.step(state.pipeline_state, action)
            return state.replace(pipeline_state=s, obs=flat(s), reward=s.reward, done=s.terminated.astype(jnp.float32))

        @property
        def observation_size(self):
            return goal_env.observation_size + 2 * goal_env.goal_size

        @property
        def action_size(self):
            return goal_env.action_size

        @property
        def backend(self):
            return "mjx"

    return BraxGoalEnv(), goal_env.max_steps


def bench_brax(steps: int, epochs: int) -> dict:
    _shim_device_put_replicated()
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac_train

    env, episode_length = brax_env()
    rows = []

    def progress(step, metrics):
        rows.append(
            {
                "step": int(step),
                "time": time.perf_counter(),
                "sps": float(metrics.get("training/sps", float("nan"))),
                "walltime": float(metrics.get("training/walltime", float("nan"))),
            }
        )

    t0 = time.perf_counter()
    sac_train.train(
        environment=env,
        num_timesteps=steps,
        episode_length=episode_length,
        num_envs=1,
        num_eval_envs=1,
        learning_rate=3e-4,
        discounting=0.995,
        batch_size=64,
        num_evals=epochs + 1,
        tau=0.005,
        min_replay_size=1000,
        max_replay_size=1_000_000,
        grad_updates_per_step=1,
        seed=0,
        network_factory=functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=(128, 128)),
        progress_fn=progress,
    )
    total = time.perf_counter() - t0
    steady = [r["sps"] for r in rows[2:]]  # rows[0] is the initial eval, rows[1] holds the compile
    sps = float(np.median(steady)) if steady else float("nan")
    return {
        "num_envs": 1,
        "grad_updates_per_step": 1,
        "batch_size": 64,
        "num_timesteps": steps,
        "env_steps_per_s": sps,
        "updates_per_s": sps,
        "wall_s": total,
        "progress": rows,
        "note": "steady-state sps from Brax's own training/sps of epochs after the first",
    }


# ---- rejax's SAC (a peer that vmaps whole training runs over seeds) ----------------------------


def _shim_for_rejax():
    """Environment fixes for rejax 0.1.3 under today's JAX (no edit to rejax itself):
    tensorflow-probability 0.25 (through distrax) reads ``jax.interpreters.xla.pytype_aval_mappings``,
    which JAX moved to ``jax._src.core``; gymnax imports matplotlib and seaborn for drawing only, so
    where they are not installed (the GPU machine) empty modules stand in."""
    import importlib.util
    import types

    from jax._src import core
    from jax.interpreters import xla

    if not hasattr(xla, "pytype_aval_mappings"):
        xla.pytype_aval_mappings = core.pytype_aval_mappings
    for top, subs in (("matplotlib", ("pyplot", "colors", "animation")), ("seaborn", ())):
        if importlib.util.find_spec(top) is not None:
            continue
        sys.modules[top] = types.ModuleType(top)
        for sub in subs:
            module = types.ModuleType(f"{top}.{sub}")
            setattr(sys.modules[top], sub, module)
            sys.modules[f"{top}.{sub}"] = module


REJAX_SETTINGS = {
    "env": "Pendulum-v1",
    "num_envs": 1,
    "num_epochs": 1,
    "batch_size": 64,
    "learning_rate": 3e-4,
    "gamma": 0.995,
    "polyak": 0.995,
    "fill_buffer": 1000,
    "eval_freq": 1000,
    "skip_initial_evaluation": True,
    "agent_kwargs": {"activation": "selu"},
    "hidden_layer_sizes": (128, 128),  # ours and Brax's: two hidden layers and the output (the paper's 3 layers)
}
REJAX_EVAL = (45, 200)  # episodes x steps: the 9,000 evaluation steps per 1,000 of ours (3 advisers x 3 goals x 1000)


def bench_rejax(seeds: int, buffer_size: int, timed: int = 2) -> dict:
    """rejax 0.1.3's SAC, ``jax.jit(jax.vmap(train))`` over ``seeds`` as its docs run it, on gymnax's
    Pendulum-v1: one call trains 1,000 env steps (one rejax evaluation period) from the state the
    last call left; the first fills the buffer and compiles, the next ``timed`` are timed."""
    _shim_for_rejax()
    import rejax
    from rejax.evaluate import evaluate

    episodes, horizon = REJAX_EVAL

    def eval_callback(algo, ts, rng):
        return evaluate(algo.make_act(ts), rng, algo.env, algo.env_params, episodes, horizon)

    algo = rejax.SAC.create(**REJAX_SETTINGS, buffer_size=buffer_size, total_timesteps=1000)
    algo = algo.replace(eval_callback=eval_callback)
    init = jax.jit(jax.vmap(algo.init_state))
    train = jax.jit(jax.vmap(lambda ts: algo.train(train_state=ts)[0]), donate_argnums=0)

    def strong(tree):
        # rejax's state mixes weakly and strongly typed scalars from call to call, and jit compiles
        # anew for each mix: fix the types (those few scalars) so every timed call reuses one program
        return jax.tree.map(lambda x: jnp.array(x, dtype=x.dtype) if getattr(x, "weak_type", False) else x, tree)

    t0 = time.perf_counter()
    state = strong(jax.block_until_ready(train(strong(init(jax.random.split(jax.random.PRNGKey(0), seeds))))))
    first_s = time.perf_counter() - t0
    misses = train._cache_size()
    times = []
    for _ in range(timed):
        t = time.perf_counter()
        state = strong(jax.block_until_ready(train(state)))
        times.append(time.perf_counter() - t)
    if train._cache_size() != misses:
        raise RuntimeError("rejax's training call compiled again between timed calls: the timing would include it")
    per_seed = 1000 / float(np.median(times))
    return {
        "seeds": seeds,
        "buffer_size": buffer_size,
        "settings": {k: v for k, v in REJAX_SETTINGS.items()},
        "evaluation": f"{episodes} episodes x {horizon} steps after every 1000 env steps",
        "rejax": getattr(rejax, "__version__", "0.1.3"),
        "first_call_s": first_s,
        "call_s": times,
        "compiled_once": True,  # checked above: no timed call compiled
        "env_steps_per_s_per_seed": per_seed,
        "env_steps_per_s_aggregate": per_seed * seeds,
    }


# ---- the paper's grid, end to end -----------------------------------------------------------


def bench_grid(seeds: int = 5, total_steps: int = 52_000, changes: tuple = ()) -> dict:
    """HER {none, future} x 3 training advisers x ``seeds`` in one vmapped program, as a user runs it."""
    t0 = time.perf_counter()
    config = TrainConfig(
        total_steps=total_steps, her="future", hyper=Hyperparameters(eval_advisers=EVAL_ADVISERS), **dict(changes)
    )
    program = make_train(config)
    cells, keys = [], []
    for relabel in (0.0, None):  # None: k/(k+1) = 0.8, "future"
        for gains in TRAIN_ADVISERS:
            hyper = dataclasses.replace(config.hyper, train_adviser=gains, her_relabel_prob=relabel)
            for s in range(1, seeds + 1):
                cells.append(traced_hparams(config, hyper))
                keys.append(jax.random.PRNGKey(s))
    hparams, keys = stack_hparams(cells), jnp.stack(keys)
    build_s = time.perf_counter() - t0
    state, table, startup_s = runner.train_in_chunks(program, keys, hparams)
    compile_s = build_s + startup_s
    wall = time.perf_counter() - t0
    sse = np.asarray(table.eval.steady_state_error)[:, -1].mean(-1)  # (cells, eval advisers)
    final = np.asarray(table.eval.final_error)[:, -1].mean(-1)
    return {
        "cells": len(cells),
        "runs": "HER {none, future} x train advisers naive/PID1/PID2 x seeds 1..%d" % seeds,
        "changes": dict(changes),
        "seeds_per_strategy": seeds,
        "episodes": program.num_chunks,
        "eval_advisers": EVAL_ADVISERS,
        "wall_s_end_to_end": wall,
        "compile_s": compile_s,
        "final_sse_by_cell": sse.tolist(),
        "final_error_by_cell": final.tolist(),
    }


# ---- the changes tried, each against the default -------------------------------------------------

# The separate actor pass per loss is no longer a setting (one update path); its
# rows stay in the committed JSON of the runs that measured it.
BEFORE = (("env_overrides", (("physics", "mjx"),)), ("eval_mode", "separate"))
CHANGES = (
    ("before: mjx.step, separate evaluation", BEFORE),
    ("lockstep evaluation only", (("env_overrides", (("physics", "mjx"),)), ("eval_mode", "lockstep"))),
    ("closed-form env step only", (("eval_mode", "separate"),)),
    ("closed-form step and lockstep evaluation", (("eval_mode", "lockstep"),)),
)
PRECISIONS = ("float32", "tensorfloat32", "bfloat16")
# Changes to the update itself, each timed as a bare update and in training beside the default.
# (bfloat16 matmuls are the --precision-seeds rows, with their learning check --precision-grid.)
UPDATE_VARIANTS = (("flat optimiser", (("agent_settings", (("flat_optimizer", True),)),)),)
# XLA's GPU command buffers (CUDA graphs): off, the default set, and with the while loop and
# conditionals captured too (the chunk's scan then runs without a host round trip per step).
COMMAND_BUFFER_TYPES = "FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN"
XLA_VARIANTS = (  # the default is the main process's own rows, on the same card in the same run
    (
        "command buffers with while and conditional",
        f"--xla_gpu_enable_command_buffer={COMMAND_BUFFER_TYPES},WHILE,CONDITIONAL",
    ),
    ("command buffers off", "--xla_gpu_enable_command_buffer="),
)


# Several envs per seed: chunks of 1,024 env steps (a multiple of 16 and 128; the paper's 1,000 is
# neither), 52 of them, the evaluation run apart (lockstep needs eval_horizon <= interval / num_envs).
ENVS_SCHEDULE = (("eval_interval", 1024), ("total_steps", 52 * 1024))


def bench_learning(num_envs: int, seeds: int, updates_per_step: int = 1) -> dict:
    """A whole training run of the MSD schedule at ``num_envs`` envs per seed (:data:`ENVS_SCHEDULE`):
    its end-to-end time and the final steady-state error of each evaluation adviser (the learning check)."""
    config = TrainConfig(
        num_envs=num_envs,
        updates_per_step=updates_per_step,
        buffer_size=TrainConfig.buffer_size // num_envs * num_envs,  # a multiple of num_envs, as the env adds
        eval_mode="separate",
        hyper=Hyperparameters(eval_advisers=EVAL_ADVISERS),
        **dict(ENVS_SCHEDULE),
    )
    program = make_train(config)
    t0 = time.perf_counter()
    state, table, compile_s = runner.train_in_chunks(program, jax.random.split(jax.random.PRNGKey(0), seeds))
    wall = time.perf_counter() - t0
    sse = np.asarray(table.eval.steady_state_error)[:, -1].mean(-1)  # (seeds, eval advisers)
    return {
        "num_envs": num_envs,
        "updates_per_step": updates_per_step,
        "update_to_data": updates_per_step / num_envs,
        "seeds": seeds,
        "buffer_size": config.buffer_size,
        "wall_s": wall,
        "compile_s": compile_s,
        "eval_advisers": EVAL_ADVISERS,
        "final_sse_by_seed": sse.tolist(),
        "final_sse_mean": sse.mean(0).tolist(),
    }


def xla_variant_rows(work: str, seeds: tuple, floor_seeds: tuple, keep=lambda row: None) -> list:
    """Ours and the bare update under each of :data:`XLA_VARIANTS`, each in a fresh process (XLA
    reads its flags once, at start); a variant this XLA rejects is kept as a failed row.
    ``keep(row)`` is called with each row as it is measured."""
    rows = []
    for name, flags in XLA_VARIANTS:
        out = os.path.join(work, f"xla_{len(rows)}.json")
        argv = [sys.executable, os.path.abspath(__file__), "--brax-steps", "0", "--no-grid", "--no-roofline",
                "--rejax-seeds", "--seeds", *map(str, seeds), "--floor-seeds", *map(str, floor_seeds),
                "--chunks", "3", "--tag", name, "--out", out]  # fmt: skip
        env = {"XLA_FLAGS": (os.environ.get("XLA_FLAGS", "") + " " + flags).strip()}
        try:
            run = run_subprocess(argv, env)
        except RuntimeError as err:
            rows.append({"variant": name, "xla_flags": env["XLA_FLAGS"], "failed": str(err)[-1500:]})
            keep(rows[-1])
            continue
        measured = read_json(out)
        rows.append({"variant": name, "xla_flags": env["XLA_FLAGS"], "process_wall_s": run["wall_s"],
                     "ours": measured["ours"], "floor": measured["floor"]})  # fmt: skip
        keep(rows[-1])
    return rows


def run_subprocess(args: list, env_changes: dict) -> dict:
    """Run a command in a fresh process (a cold or warm compilation cache); its wall time."""
    import subprocess

    env = dict(os.environ, **env_changes)
    t = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return {"argv": args, "wall_s": wall, "stdout_tail": proc.stdout[-2000:], "stderr_tail": proc.stderr[-1500:]}


def cached_grid_runs(out_dir: str, grid_steps: int) -> list:
    """The paper grid twice in fresh processes sharing one new persistent cache: cold, then warm."""
    import tempfile

    cache = tempfile.mkdtemp(prefix="aac-jax-cache-")
    rows = []
    for label in ("cold", "warm"):
        out = os.path.join(out_dir, f"grid_{label}.json")
        run = run_subprocess(
            [
                sys.executable,
                os.path.abspath(__file__),
                "--grid-only",
                "--compile-cache",
                cache,
                "--grid-steps",
                str(grid_steps),
                "--out",
                out,
            ],
            {},
        )
        grid = read_json(out)["grid"]
        rows.append({"cache": label, "process_wall_s": run["wall_s"], **grid})
    return rows


def sweep_runs(spec: str, out_dir: str, warm: bool = True) -> list:
    """``aac-jax sweep SPEC`` (what ``make paper`` runs) in fresh processes sharing one new cache: cold, then warm."""
    import tempfile

    cache = tempfile.mkdtemp(prefix="aac-jax-cache-")
    rows = []
    for label in ("cold", "warm") if warm else ("cold",):
        out = os.path.join(out_dir, f"sweep_{label}")
        aac_jax = [sys.executable, "-m", "aac_jax.cli"]
        run = run_subprocess(
            [*aac_jax, "sweep", spec, "--out", out, "--overwrite", "--no-progress", "--compile-cache", cache], {}
        )
        meta = read_json(os.path.join(out, "config.json"))
        rows.append(
            {
                "cache": label,
                "spec": spec,
                "out": out,
                "process_wall_s": run["wall_s"],
                "sweep_wall_s": meta["wall_time_s"],
                "per_env": meta["per_env"],
            }
        )
    return rows


@dataclasses.dataclass(frozen=True)
class Args:
    """Ours against Brax's SAC, the bare-update floor, the changes tried, the grid and the sweep, timed."""

    seeds: tuple[int, ...] = (1, 8, 64, 256, 1024)
    """Seed counts timed (none: skip)."""
    chunks: int = 3
    """Timed 1000-step chunks per seed count."""
    brax_steps: int = 41_000
    """Brax SAC env steps (0: skip Brax)."""
    brax_epochs: int = 4
    """Brax's training epochs (its progress points)."""
    no_grid: bool = False
    """Skip the paper-grid timing."""
    floor_seeds: tuple[int, ...] = (1, 256)
    """Seed counts of the bare-update floor."""
    grid_steps: int = 52_000
    """Steps of the paper grid's runs."""
    unroll: int = 1
    """Scan unroll of training and evaluation."""
    tag: str = ""
    """A label stored in the JSON (e.g. the XLA flags tried)."""
    memory_limit_gib: Optional[float] = None
    """Device memory to plan buffers for (default: what the device reports)."""
    devices: Optional[str] = None
    """all|N: also time each seed count sharded over N devices, beside the unsharded path through the
    same driver (the sharding's no-slowdown check)."""
    changes: bool = False
    """Also time the changes tried (before/after rows) at --changes-seeds."""
    changes_seeds: tuple[int, ...] = (1, 256)
    """Seed counts of the changes tried."""
    precision_seeds: tuple[int, ...] = ()
    """Time each matmul precision at these seed counts (e.g. 256 1024)."""
    precision_grid: bool = False
    """Train the paper grid under each matmul precision (the learning check)."""
    no_roofline: bool = False
    """Skip the roofline: the device's measured ceilings and each row's update cost."""
    rejax_seeds: tuple[int, ...] = (1, 16, 256)
    """Seed counts of rejax's SAC (none: skip rejax)."""
    rejax_buffers: tuple[int, ...] = (131_072, 1_000_000)
    """rejax replay-buffer sizes (131,072 is its default; 1e6 the paper's)."""
    update_variants: bool = False
    """Also time the update variants (flat optimiser, bfloat16) as bare updates and in training at --floor-seeds."""
    xla_variants: bool = False
    """Also time ours and the bare update under XLA's command-buffer settings, each in a fresh process."""
    num_envs: tuple[int, ...] = ()
    """Envs per seed to time beside 1 (e.g. 16 128), at each of --floor-seeds seeds."""
    learning_envs: tuple[int, ...] = ()
    """Train the MSD schedule at each of these envs per seed (e.g. 1 16 128): the learning check."""
    learning_seeds: int = 8
    """Seeds of each learning-check run."""
    learning_same_updates: bool = False
    """Also train each --learning-envs count above 1 at update-to-data 1 (updates_per_step = num_envs):
    the same updates as 1 env per seed, from num_envs times the envs."""
    cache_grid: bool = False
    """The paper grid in two fresh processes sharing a new compilation cache (cold, warm)."""
    sweep: Annotated[Optional[str], tyro.conf.arg(metavar="SPEC")] = None
    """Time `aac-jax sweep SPEC` cold and warm (fresh processes, one new cache)."""
    sweep_cold_only: bool = False
    """Time the sweep cold only."""
    work: Optional[str] = None
    """Folder for the sweep outputs and subprocess JSON."""
    grid_only: bool = False
    """(Internal: the grid alone, in a subprocess of --cache-grid.)"""
    compile_cache: Optional[str] = None
    """(Internal: the compilation cache of that subprocess.)"""
    out: str = "results/bench_gpu.json"
    """JSON file to write."""


def main(argv=None):
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, argv, __doc__)
    if args.compile_cache:
        compile_cache.enable(args.compile_cache)
    try:
        devices = sharding.parse_devices(args.devices)
    except ValueError as err:
        script_error(str(err))
    if any(s < 1 for s in args.seeds) or args.chunks < 1 or args.chunks > 50:
        script_error("--seeds must be positive and --chunks in 1..50")
    if args.rejax_seeds and not args.grid_only and importlib.util.find_spec("rejax") is None:
        script_error(
            "rejax is not installed: pip install rejax==0.1.3 gymnax==0.0.9 tensorflow-probability==0.25.0 "
            "(BENCHMARKS.md, 'rejax'), or pass --rejax-seeds with no values to leave it out"
        )
    info = device_info()
    if args.memory_limit_gib:
        info["memory_limit_bytes"] = int(args.memory_limit_gib * 2**30)
    print(f"device: {info['device_kind']} ({info['platform']}), jax {info['jax']}", flush=True)
    result = {
        "benchmark": "mass_spring_damper, SAC+HER future, UTD 1, batch 64, 3 eval advisers per episode",
        "device": info,
        "argv": sys.argv,
        "tag": args.tag,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "ours": [],
        "brax": None,
        "grid": None,
        "rejax": [],
    }

    def save():
        write_json(args.out, result)

    def record(key: str, row, text: str = "") -> None:
        """Keep a measured row (appended where ``result[key]`` is a list), say it, and save: a
        command cut off by its time limit keeps every row measured so far."""
        if isinstance(result.get(key), list):
            result[key].append(row)
        else:
            result[key] = row
        if text:
            print(text, flush=True)
        save()

    if args.grid_only:
        result["grid"] = bench_grid(total_steps=args.grid_steps)
        save()
        return
    work = args.work or os.path.join(os.path.dirname(os.path.abspath(args.out)), "bench_work")
    os.makedirs(work, exist_ok=True)
    if args.brax_steps:
        row = bench_brax(args.brax_steps, args.brax_epochs)
        record("brax", row, f"brax sac, 1 env: {row['env_steps_per_s']:.0f} env steps/s ({row['wall_s']:.1f} s in all)")
    if not args.no_roofline:
        ceilings = roofline.device_ceilings()
        record("ceilings", ceilings, f"ceilings: copy {ceilings['copy_bytes_per_s'] / 1e9:.0f} GB/s, matmul "
               f"{ceilings['matmul_flops_per_s_float32'] / 1e12:.1f} TFLOP/s float32, launch "
               f"{ceilings['launch']['seconds_per_kernel'] * 1e6:.2f} us a kernel")  # fmt: skip
        small = make_train(TrainConfig(buffer_size=2000, hyper=Hyperparameters(eval_advisers=EVAL_ADVISERS)))
        record("update_cost", roofline.update_cost(small)._asdict())
        result["xla_update_cost"] = {str(n): roofline.xla_update_cost(small, n) for n in args.floor_seeds}
    for buffer_size in args.rejax_buffers if args.rejax_seeds else ():
        for n in args.rejax_seeds:
            row = bench_rejax(n, buffer_size)
            said = f"rejax sac, {n} seeds, buffer {buffer_size}: {row['env_steps_per_s_per_seed']:.0f} env steps/s "
            record("rejax", row, said + f"per seed, {row['env_steps_per_s_aggregate']:.0f} aggregate")
    if devices is not None:
        result["sharding"] = []
        for n in args.seeds:
            for d in (None, devices):
                row = bench_ours(n, args.chunks, info["memory_limit_bytes"], args.unroll, devices=d)
                said = "" if "skipped" in row else f"{n:>5} seeds, {row['path']}: compile {row['compile_s']:.1f} s, "
                record("sharding", row, said and said + f"{row['env_steps_per_s_per_seed']:.0f} env steps/s per seed")
    for n in args.seeds:
        row = bench_ours(n, args.chunks, info["memory_limit_bytes"], args.unroll)
        if "skipped" in row:
            said = f"{n:>5} seeds: skipped, {row['skipped']}"
        else:
            brax = result["brax"]["env_steps_per_s"] if result["brax"] else float("nan")
            said = (
                f"{n:>5} seeds: compile {row['compile_s']:.1f} s, {row['env_steps_per_s_per_seed']:.0f} env steps/s "
                f"per seed, {row['updates_per_s_aggregate']:.0f} updates/s aggregate "
                f"({row['updates_per_s_aggregate'] / brax:.1f}x Brax), buffer {row['buffer_size_per_seed']}"
                f"{' (reduced to fit)' if row['buffer_reduced'] else ''}, peak "
                f"{(row['peak_bytes_in_use'] or 0) / 2**30:.2f} GiB"
            )
        record("ours", row, said)
    result["floor"] = []
    for n in args.floor_seeds:
        row = bench_floor(n)
        said = f"{n:>5} seeds: bare learner update alone {row['updates_per_s_per_seed']:.0f}/s per seed, "
        record("floor", row, said + f"{row['updates_per_s_aggregate']:.0f}/s aggregate")
    if args.update_variants:
        result["update_variants"] = []
        for name, changes in UPDATE_VARIANTS:
            for n in args.floor_seeds:
                floor = bench_floor(n, changes=changes, variant=name)
                row = bench_ours(n, args.chunks, info["memory_limit_bytes"], args.unroll, changes=changes, variant=name)
                said = f"{name}, {n} seeds: bare update {floor['updates_per_s_per_seed']:.0f}/s per seed, training "
                record("update_variants", {"floor": floor, "ours": row}, said + f"{row['env_steps_per_s_per_seed']:.0f}"
                       " env steps/s per seed")  # fmt: skip
    for n_envs in args.num_envs:
        result.setdefault("num_envs", [])
        for n in args.floor_seeds:
            changes = (("num_envs", n_envs), ("eval_mode", "separate"), *ENVS_SCHEDULE)
            row = bench_ours(n, args.chunks, info["memory_limit_bytes"], args.unroll, changes=changes,
                             variant=f"{n_envs} envs per seed")  # fmt: skip
            said = f"{n_envs} envs per seed, {n} seeds: {row['env_steps_per_s_per_seed']:.0f} env steps/s per seed, "
            record("num_envs", row, said + f"{row['updates_per_s_per_seed']:.0f} updates/s per seed")
    same = [(n, n) for n in args.learning_envs if n > 1] if args.learning_same_updates else []
    for n_envs, updates in [(n, 1) for n in args.learning_envs] + same:
        result.setdefault("learning", [])
        row = bench_learning(n_envs, args.learning_seeds, updates)
        said = f"learning at {n_envs} envs per seed, update-to-data {updates / n_envs:g}, {args.learning_seeds} seeds: "
        record(
            "learning",
            row,
            said + f"{row['wall_s']:.1f} s, final sse " + " ".join(f"{v:.3g}" for v in row["final_sse_mean"]),
        )
    if args.xla_variants:
        result["xla_variants"] = []
        xla_variant_rows(work, (1,), (1,), lambda row: record("xla_variants", row))  # the launch-bound case
        for row in result["xla_variants"]:
            if "failed" in row:
                print(f"{row['variant']}: failed", flush=True)
                continue
            print(f"{row['variant']}: 1 seed {row['ours'][0]['env_steps_per_s_per_seed']:.0f} env steps/s, bare update "
                  + ", ".join(f"{f['seeds']} seeds {f['updates_per_s_per_seed']:.0f}/s" for f in row["floor"]), flush=True)  # fmt: skip
        save()
    if args.changes:
        result["changes"] = []
        for name, changes in CHANGES:
            for n in args.changes_seeds:
                row = bench_ours(n, args.chunks, info["memory_limit_bytes"], args.unroll, changes=changes, variant=name)
                said = f"{name}, {n} seeds: compile {row['compile_s']:.1f} s, "
                said += f"{row['env_steps_per_s_per_seed']:.0f} env steps/s per seed, "
                record("changes", row, said + f"{row['hlo']['per_step']['total']} kernels per step")
    if args.precision_seeds:
        result["precision"] = []
        for precision in PRECISIONS:
            for n in args.precision_seeds:
                row = bench_ours(
                    n,
                    args.chunks,
                    info["memory_limit_bytes"],
                    args.unroll,
                    changes=(("matmul_precision", precision),),
                    variant=precision,
                )
                said = f"{precision}, {n} seeds: {row['env_steps_per_s_per_seed']:.0f} env steps/s per seed, "
                record("precision", row, said + f"{row['updates_per_s_aggregate']:.0f} updates/s aggregate")
    if not args.no_grid:
        row = bench_grid(total_steps=args.grid_steps)
        said = f"paper grid ({row['cells']} runs, {row['episodes']} episodes): {row['wall_s_end_to_end']:.1f} s end to "
        record("grid", row, said + f"end, compile {row['compile_s']:.1f} s")
    if args.precision_grid:
        result["precision_grid"] = []
        for precision in PRECISIONS:
            row = bench_grid(total_steps=args.grid_steps, changes=(("matmul_precision", precision),))
            record("precision_grid", row, f"paper grid under {precision}: {row['wall_s_end_to_end']:.1f} s")
    if args.cache_grid:
        result["grid_cache"] = cached_grid_runs(work, args.grid_steps)
        for row in result["grid_cache"]:
            print(
                f"paper grid, {row['cache']} cache: {row['wall_s_end_to_end']:.1f} s "
                f"(compile {row['compile_s']:.1f} s), process {row['process_wall_s']:.1f} s",
                flush=True,
            )
        save()
    if args.sweep:
        result["sweep"] = sweep_runs(args.sweep, work, warm=not args.sweep_cold_only)
        for row in result["sweep"]:
            print(f"aac-jax sweep {row['spec']}, {row['cache']} cache: {row['process_wall_s']:.1f} s", flush=True)
        save()
    save()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
