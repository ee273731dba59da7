"""CPU (or GPU) env steps/s of every env at N parallel envs, with the PID adviser, under jit + vmap.

python experiments/bench_envs.py --envs 1024 --steps 200 --out results/bench_envs.json
XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/bench_envs.py \
    --names fetch_reach fetch_push fetch_pick_and_place --envs 1 1024 --steps 10 --merge
python experiments/bench_envs.py --names fetch_push --envs 4096 --set physics=mjx-warp --bare  # on a GPU

A row times the whole env step (``kind`` "env": random actions, the step, the adviser, the reward
and success rule, the auto-reset) or, with ``--bare``, also the env's physics alone (``kind``
"bare", :func:`bare_physics`: a Fetch env's MuJoCo model stepped ``n_substeps`` times per env step
under constant controls, the loop MJX's own speed tests time), so the two give the env's overhead
over its backend's physics.  The backend is the row's ``physics`` (the env's ``physics`` setting).

With ``--merge`` the rows of other (env, parallel envs) pairs already in ``--out`` are kept.
Every row records the XLA flags it ran under: batched MJX Fetch on XLA:CPU needs the older
fusion emitters (docs/tutorials/fetch.md).
"""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp

from aac_jax import envs
from aac_jax.advising import adviser
from aac_jax.cli import parse_script
from aac_jax.core.presets import random_batch_rollout
from aac_jax.files import read_json, write_json
from aac_jax.run import flags
from aac_jax.run.benchmark import time_compiled
from aac_jax.xla import cpu_backend


def _row(env, kind: str, n: int, steps: int, compile_s: float, elapsed: float, overrides: tuple) -> dict:
    return {
        "env": env.name,
        "kind": kind,
        "physics": getattr(env.config, "physics", "closed_form"),
        "parallel_envs": n,
        "steps": steps,
        "compile_s": compile_s,
        "run_s": elapsed,
        "env_steps_per_s": n * steps / elapsed,
        "overrides": dict(overrides),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
    }


def _make(name: str, n: int, overrides: tuple):
    """The env, on the warp backend with its contact pool sized for the ``n`` worlds timed
    (unless ``worlds`` is given)."""
    settings = dict(overrides)
    if settings.get("physics") == "mjx-warp":
        settings.setdefault("worlds", n)
    return envs.make(name, **settings)


def measure(name: str, n: int, steps: int, overrides: tuple = ()) -> dict:
    """The whole env step of ``n`` envs (:func:`aac_jax.core.presets.random_batch_rollout`)."""
    env = _make(name, n, overrides)
    pid = adviser.PID(1.3, 0.1, 0.1)

    run = jax.jit(random_batch_rollout(env, pid, n, steps))
    _, compile_s, elapsed = time_compiled(run, jax.random.PRNGKey(0))
    return _row(env, "env", n, steps, compile_s, elapsed, overrides)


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


def measure_bare(name: str, n: int, steps: int, overrides: tuple = ()) -> dict:
    env = _make(name, n, overrides)
    _, compile_s, elapsed = time_compiled(jax.jit(bare_physics(env, n, steps)), jax.random.PRNGKey(0))
    return _row(env, "bare", n, steps, compile_s, elapsed, overrides)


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


def main():
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, None, __doc__)
    overrides = tuple(args.set)
    rows = []
    for name in args.names or envs.names():
        for n in args.envs:
            for timed in (measure, measure_bare) if args.bare else (measure,):
                row = timed(name, n, args.steps, overrides)
                rows.append(row)
                print(
                    f"{name:>20} {row['physics']:>11} {row['kind']:>4}: {row['env_steps_per_s']:,.0f} env steps/s "
                    f"at {n} envs (compile {row['compile_s']:.1f} s)",
                    flush=True,
                )
    if args.merge and os.path.exists(args.out):
        key = lambda row: (  # noqa: E731
            row["env"],
            row.get("kind", "env"),
            row["parallel_envs"],
            sorted(row.get("overrides", {}).items()),
        )
        timed = {repr(key(row)) for row in rows}
        kept = [row for row in read_json(args.out)["runs"] if repr(key(row)) not in timed]
        rows = kept + rows
    write_json(args.out, {"device": jax.devices()[0].device_kind, "runs": rows})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
