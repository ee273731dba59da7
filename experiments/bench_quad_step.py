"""Cost of one quadcopter control step (50 internal steps) under each rigid-body integrator.

Times a jitted 200-step rollout of a batch of quadcopters with random actions, for the
closed-form free-body step (the default) and for mjx.step, and writes both to JSON:
    python experiments/bench_quad_step.py --out results/bench_quad_step.json [--batch 20]
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

import aac_jax  # noqa: F401  (sets up the CPU backend before JAX starts)
from aac_jax import envs
from aac_jax.bench.timing import time_compiled
from aac_jax.cli import parse_script
from aac_jax.files import write_json
from aac_jax.xla import cpu_backend


def time_rollout(rigid_body: str, batch: int, steps: int) -> dict:
    env = envs.make("quadcopter", rigid_body=rigid_body)
    keys = jax.random.split(jax.random.PRNGKey(0), batch)
    actions = jax.random.uniform(jax.random.PRNGKey(1), (steps, batch, 4), minval=-1.0, maxval=1.0)

    @jax.jit
    def rollout(keys, actions):
        state = jax.vmap(env.reset)(keys)

        def body(s, a):
            s = jax.vmap(env.step)(s, a)
            return s, s.obs.achieved_goal

        return jax.lax.scan(body, state, actions)[1]

    out, compile_s, run_s = time_compiled(rollout, keys, actions)
    return {
        "rigid_body": rigid_body,
        "batch": batch,
        "control_steps": steps,
        "compile_s": compile_s,
        "ms_per_control_step": 1e3 * run_s / steps,
        "finite": bool(jnp.all(jnp.isfinite(out))),
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """The quadcopter's control step, timed."""

    out: str = "results/bench_quad_step.json"
    """JSON file to write."""
    batch: int = 20
    """Quadcopters stepped together (vmapped)."""
    steps: int = 200
    """Control steps timed."""


def main(argv=None) -> int:
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, argv, __doc__)
    rows = [time_rollout(rb, args.batch, args.steps) for rb in ("closed_form", "mjx")]
    report = {"device": str(jax.devices()[0].device_kind), "jax_version": jax.__version__, "rows": rows}
    for r in rows:
        print(
            f"{r['rigid_body']:12s} batch {r['batch']}: {r['ms_per_control_step']:.3f} ms per control step "
            f"(compile {r['compile_s']:.1f} s)"
        )
    write_json(args.out, report)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
