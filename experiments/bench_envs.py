"""CPU (or GPU) env steps/s of every env at N parallel envs, with the PID adviser, under jit + vmap.

python experiments/bench_envs.py --envs 1024 --steps 200 --out results/bench_envs.json
XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/bench_envs.py \
    --names fetch_reach fetch_push fetch_pick_and_place --envs 1 1024 --steps 10 --merge
python experiments/bench_envs.py --names fetch_push --envs 4096 --set physics=mjx-warp --bare  # on a GPU
python experiments/bench_envs.py --names fetch_push --envs 4096 --set physics=mjx-warp --bare --profile

A row times the whole env step (``kind`` "env": random actions, the step, the adviser, the reward
and success rule, the auto-reset) or, with ``--bare``, also the env's physics alone (``kind``
"bare", :func:`bare_physics`: a Fetch env's MuJoCo model stepped ``n_substeps`` times per env step
under constant controls, the loop MJX's own speed tests time), so the two give the env's overhead
over its backend's physics.  The backend is the row's ``physics`` (the env's ``physics`` setting).

``--profile`` also times the parts of the step (:func:`part`; kinds "hook", "step" and "reset"),
so that each difference is one part's cost, and traces one call of the whole step with
``jax.profiler`` (the "env" row's ``trace``: kernels per env step, the device's busy fraction, the
kernels that take the most time) and, on warp, counts the CUDA graphs warp captured
(``warp_graphs``).  ``--graph-mode`` steps the warp backend under another of MuJoCo Warp's CUDA-graph
modes (a row's ``graph_mode``), to see what warp's own graph capture costs or saves.

With ``--merge`` the rows of other (env, parallel envs) pairs already in ``--out`` are kept.
Every row records the XLA flags it ran under: batched MJX Fetch on XLA:CPU needs the older
fusion emitters (docs/tutorials/fetch.md).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import os
import time
from typing import NamedTuple

import jax
import jax.numpy as jnp

from aac_jax import envs
from aac_jax.advising import adviser
from aac_jax.bench.timing import trace_call
from aac_jax.cli import parse_script, script_error
from aac_jax.core.presets import random_batch_rollout
from aac_jax.files import read_json, write_json
from aac_jax.run import flags
from aac_jax.xla import cpu_backend

GRAPH_MODES = ("warp", "jax", "none")
"""MuJoCo Warp's CUDA-graph modes (``warp.JaxCallableGraphMode``): warp captures a graph per set
of buffer addresses and replays it (MJX's default on a GPU); JAX captures it inside its own
program; none captures no graph."""

PARTS = ("substeps", "hook", "step", "reset")
"""The parts of the env step ``--profile`` times (:func:`part`)."""


def _row(env, kind: str, n: int, steps: int, compile_s: float, elapsed: float, overrides: tuple) -> dict:
    return {
        "env": env.name,
        "kind": kind,
        "physics": getattr(env.config, "physics", "closed_form"),
        "graph_mode": _graph_mode(env),
        "parallel_envs": n,
        "steps": steps,
        "compile_s": compile_s,
        "run_s": elapsed,
        "env_steps_per_s": n * steps / elapsed,
        "overrides": dict(overrides),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


def _graph_mode(env) -> str | None:
    """The warp env's CUDA-graph mode (None on any other backend)."""
    if not getattr(env, "warp", False):
        return None
    return env.mjx_model.opt._impl.graph_mode.name.lower()


def _make(name: str, n: int, overrides: tuple, graph_mode: str | None = None):
    """The env, on the warp backend with its contact pool sized for the ``n`` worlds timed
    (unless ``worlds`` is given) and stepped under ``graph_mode`` (None: MJX's default for the
    device, warp's own graphs on a GPU)."""
    settings = dict(overrides)
    if settings.get("physics") == "mjx-warp":
        settings.setdefault("worlds", n)
    env = envs.make(name, **settings)
    if getattr(env, "warp", False) and graph_mode not in (None, _graph_mode(env)):
        import warp

        mode = getattr(warp.JaxCallableGraphMode, graph_mode.upper())
        opt = env.mjx_model.opt
        env.mjx_model = env.mjx_model.replace(opt=opt.replace(_impl=opt._impl.replace(graph_mode=mode)))
    return env


def warp_graphs(clear: bool = False) -> list | None:
    """The CUDA graphs warp holds per FFI callable (each at most ``graph_cache_max``, after which
    warp drops the oldest and captures again), or None without warp; ``clear`` drops them first
    (so that a count after one program's calls is that program's)."""
    try:
        from warp._src.jax import ffi as warp_ffi
    except ImportError:
        return None
    if clear:
        warp_ffi.clear_jax_callable_graph_cache()
    return [
        {"callable": c.name, "graphs": c.graph_cache_size, "graph_cache_max": c.graph_cache_max}
        for c in list(warp_ffi._FFI_CALLABLE_REGISTRY.values())
        if c.graph_cache_size or not clear
    ]


def part(env, adviser, kind: str, n: int, steps: int):
    """A function of a key: one part of the env step, ``steps`` times over ``n`` envs, so that the
    differences between :data:`PARTS` and the whole step are each part's cost:

    * ``substeps`` (envs whose state is MuJoCo's): the ``n_substeps`` physics steps of each
      control step under constant controls, on warp from the carried state and back to it (the
      bare loop cut into control steps);
    * ``hook``: the physics hook alone under random actions: the action's mocap and finger
      targets, the ``n_substeps`` physics steps and, on warp, the carried state and its observation;
    * ``step``: ``env.step``: the hook, then (JAX backend) the observation, the reward and success
      rules and the adviser;
    * ``reset``: ``env.reset``: the goal and block draw and the start's positions (which the
      whole step's auto-reset runs for every env, keeping the fresh state where an episode ended)."""
    if kind not in PARTS:
        raise ValueError(f"unknown part {kind!r}; parts: {PARTS}")
    from aac_jax.envs import _mjx

    warp, substeps = getattr(env, "warp", False), int(getattr(env.config, "n_substeps", 1))

    def control_step(data):
        """``n_substeps`` physics steps, from and back to what the env carries."""
        mjx = _mjx.load()
        mujoco = env._warp_data.replace(**data.state) if warp else data
        mujoco = jax.lax.fori_loop(0, substeps, lambda _, d: mjx.step(env.mjx_model, d), mujoco)
        return data.replace(state={k: getattr(mujoco, k) for k in data.state}) if warp else mujoco

    def run(key):
        k_reset, k_act = jax.random.split(key)
        if kind == "reset":

            def fresh(total, k):
                s = jax.vmap(lambda kk: env.reset(kk, adviser))(jax.random.split(k, n))
                return total + jnp.sum(s.obs.observation), None

            return jax.lax.scan(fresh, jnp.zeros(()), jax.random.split(k_reset, steps))[0]
        state = jax.vmap(lambda k: env.reset(k, adviser))(jax.random.split(k_reset, n))
        if kind == "substeps":
            return jax.lax.fori_loop(0, steps, lambda _, d: jax.vmap(control_step)(d), state.data)
        actions = jax.random.uniform(k_act, (steps, n, env.action_size), minval=-1, maxval=1)
        if kind == "hook":
            hook = jax.vmap(env._physics_step)
            return jax.lax.scan(lambda d, a: (hook(d, a), None), state.data, actions)[0]
        step = jax.vmap(lambda s, a: env.step(s, a, adviser))
        return jax.lax.scan(lambda s, a: (step(s, a), None), state, actions)[0]

    return run


def bare_physics(env, n: int, steps: int):
    """A function of a key: the env's physics alone, ``n`` worlds from the env's own training starts.
    An env whose state is MuJoCo's (the Fetch envs, either backend) steps its model
    ``steps * n_substeps`` times under constant controls, the loop MJX's own speed tests time; any
    other env calls its physics hook ``steps`` times under a zero action."""
    from aac_jax.envs import _mjx

    substeps = int(getattr(env.config, "n_substeps", 1))
    mujoco_state = hasattr(env, "_start_data")

    def run(key):
        starts = jax.vmap(env.reset)(jax.random.split(key, n)).data
        if not mujoco_state:
            zero = jnp.zeros((n, env.action_size), jnp.float32)
            hook = jax.vmap(env._physics_step)
            return jax.lax.fori_loop(0, steps, lambda _, d: hook(d, zero), starts)
        mjx = _mjx.load()
        warp = getattr(env, "warp", False)
        data = jax.vmap(lambda s: env._warp_data.replace(**s))(starts.state) if warp else starts
        step = jax.vmap(lambda d: mjx.step(env.mjx_model, d))
        return jax.lax.fori_loop(0, steps * substeps, lambda _, d: step(d), data).qpos

    return run


class Program(NamedTuple):
    """One timed row's program: what it times, on which env, as a function of a key."""

    env: object
    kind: str
    n: int
    run: object


def program(name: str, n: int, steps: int, kind: str, overrides: tuple = (), graph_mode=None) -> Program | None:
    """The program of a row of ``kind``: "env" (the whole step,
    :func:`aac_jax.core.presets.random_batch_rollout`), "bare" (:func:`bare_physics`) or one of
    :data:`PARTS` (:func:`part`); None for "substeps" on an env whose state is not MuJoCo's."""
    env = _make(name, n, overrides, graph_mode)
    pid = adviser.PID(1.3, 0.1, 0.1)
    if kind == "substeps" and not hasattr(env, "_start_data"):
        return None
    if kind == "env":
        run = random_batch_rollout(env, pid, n, steps)
    elif kind == "bare":
        run = bare_physics(env, n, steps)
    else:
        run = part(env, pid, kind, n, steps)
    return Program(env, kind, n, jax.jit(run))


def compile_all(programs: list, threads: int) -> list:
    """Each program lowered (one at a time: tracing is Python) and compiled, ``threads`` at once
    (XLA compiles outside Python's lock); ``(compiled, seconds of its own compile)`` each."""
    key = jax.random.PRNGKey(0)
    lowered = [p.run.lower(key) for p in programs]

    def compile_one(low):
        start = time.perf_counter()
        compiled = low.compile()
        return compiled, time.perf_counter() - start

    if threads <= 1:
        return [compile_one(low) for low in lowered]
    with concurrent.futures.ThreadPoolExecutor(threads) as pool:
        return list(pool.map(compile_one, lowered))


def time_program(p: Program, compiled, compile_s: float, steps: int, overrides: tuple, profile: bool) -> dict:
    """One row: a warm-up call, a timed call and (``profile``, whole-step rows) a traced call."""
    key = jax.random.PRNGKey(0)
    warp_graphs(clear=True)
    jax.block_until_ready(compiled(key))
    start = time.perf_counter()
    jax.block_until_ready(compiled(key))
    row = _row(p.env, p.kind, p.n, steps, compile_s, time.perf_counter() - start, overrides)
    if profile:
        row["warp_graphs"] = warp_graphs()
        row["trace"] = trace_call(compiled, (key,), steps, "env_step")
    return row


def wait_for(pids: tuple) -> None:
    """Return once none of the processes ``pids`` runs (others sharing the device while this
    compiles, which must not share it while this times)."""
    for pid in pids:
        while True:
            try:
                os.kill(pid, 0)
            except (ProcessLookupError, PermissionError):
                break
            time.sleep(1.0)


@dataclasses.dataclass(frozen=True)
class Args:
    """Env steps/s of many parallel envs."""

    envs: tuple[int, ...] = (1024,)
    """Parallel envs (each count timed in turn)."""
    steps: int = 200
    """Steps timed."""
    names: tuple[str, ...] = ()
    """Envs to time (default: every registered one)."""
    out: str = "results/bench_envs.json"
    """JSON file to write."""
    merge: bool = False
    """Keep the rows of ``--out`` for (env, parallel envs, overrides) rows not timed now."""
    set: tuple[flags.NameValue, ...] = ()
    """Env settings NAME=VALUE for every env timed (e.g. solver_iterations=100 ls_iterations=50
    task_contacts=false: Gymnasium-Robotics' Fetch solver and contacts; physics=mjx-warp: MuJoCo Warp)."""
    bare: bool = False
    """Also time each env's physics alone (rows of kind "bare"), for the env's overhead over it."""
    profile: bool = False
    """Also time the parts of the step (rows of kinds hook, step, reset) and trace the whole step."""
    compile_threads: int = 1
    """Programs compiled at once before any is timed (1: each compiled just before it is timed).
    A row's compile_s is its own compile's wall time, which others running beside it lengthen."""
    wait_for: tuple[int, ...] = ()
    """Processes to wait for before timing (ones sharing the device only while this compiles)."""
    graph_mode: tuple[str, ...] = ()
    """Warp envs: MuJoCo Warp's CUDA-graph modes to time each row under (warp, jax, none; default:
    MJX's own choice for the device, warp on a GPU)."""


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    overrides = tuple(args.set)
    unknown = sorted(set(args.graph_mode) - set(GRAPH_MODES))
    if unknown:
        script_error(f"unknown --graph-mode {unknown}; modes: {list(GRAPH_MODES)}")
    kinds = ["env"] + (["bare"] if args.bare else []) + (list(PARTS) if args.profile else [])
    jobs = [
        (name, n, graph_mode, kind)
        for name in args.names or envs.names()
        for n in args.envs
        for graph_mode in args.graph_mode or (None,)
        for kind in kinds
    ]
    rows = []

    def report(row):
        rows.append(row)
        mode = f" graph {row['graph_mode']}" if row["graph_mode"] else ""
        print(
            f"{row['env']:>20} {row['physics']:>11}{mode} {row['kind']:>5}: {row['env_steps_per_s']:,.0f} "
            f"env steps/s at {row['parallel_envs']} envs (compile {row['compile_s']:.1f} s)",
            flush=True,
        )
        if "trace" in row:
            t = row["trace"]
            print(
                f"{'':>20} trace: {t['kernels_per_env_step']:,.0f} kernels an env step, busy "
                f"{t['busy_fraction']:.0%}; top: "
                + ", ".join(f"{k['name'][:40]} {k['share']:.0%}" for k in t["top"][:4]),
                flush=True,
            )

    if args.compile_threads > 1:
        programs = [program(name, n, args.steps, kind, overrides, mode) for name, n, mode, kind in jobs]
        programs = [p for p in programs if p is not None]
        compiled = compile_all(programs, args.compile_threads)
        print(f"compiled {len(programs)} programs, {args.compile_threads} at once", flush=True)
        wait_for(args.wait_for)
        for p, (fn, compile_s) in zip(programs, compiled):
            row = time_program(p, fn, compile_s, args.steps, overrides, args.profile)
            report({**row, "compile_threads": args.compile_threads})
    else:
        wait_for(args.wait_for)
        for name, n, mode, kind in jobs:
            p = program(name, n, args.steps, kind, overrides, mode)
            if p is None:
                continue
            ((fn, compile_s),) = compile_all([p], 1)
            report(time_program(p, fn, compile_s, args.steps, overrides, args.profile))
    if args.merge and os.path.exists(args.out):
        key = lambda row: (  # noqa: E731
            row["env"],
            row.get("kind", "env"),
            row["parallel_envs"],
            sorted(row.get("overrides", {}).items()),
            row.get("graph_mode"),
        )
        timed = {repr(key(row)) for row in rows}
        kept = [row for row in read_json(args.out)["runs"] if repr(key(row)) not in timed]
        rows = kept + rows
    write_json(args.out, {"device": jax.devices()[0].device_kind, "runs": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
