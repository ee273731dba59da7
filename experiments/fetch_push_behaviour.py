"""What a push actor does: does its gripper reach the block, and does the block move?

The push sweeps on a GPU did not learn (results/fetch/FETCH.md). This rolls out each run's exported
actor (``actors.msgpack``, written by experiments/export_actors.py) deterministically from the env's
own random starts, beside uniformly random actions from the same starts, and counts per episode:
the gripper's closest approach to the block, and whether the block moved at all. It runs on the CPU
with MJX's JAX backend (``physics=mjx`` replaces the run's own backend: the dynamics of both are
compared in FETCH.md).

    XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/fetch_push_behaviour.py /tmp/sweeps/fetch_push_gpu_normalised/fetch_push \\
        --out results/fetch/push_behaviour.json
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import sys
import time
from typing import Annotated

import tyro

from aac_jax import files
from aac_jax.cli import parse_script, script_error
from aac_jax.errors import BadInput
from aac_jax.xla import cpu_backend

MOVED_M = 0.01
"""The block moved when it got this far from where the episode found it, in metres."""
REACHED_M = 0.05
"""The gripper reached the block when its grip site came this close to the block's centre."""


@dataclasses.dataclass(frozen=True)
class Args:
    """Roll out a push sweep's actors and random actions; write what the gripper and block did."""

    run_dir: Annotated[str, tyro.conf.Positional]
    """A push sweep's env folder (config.json, actors.msgpack)."""
    out: str = "results/fetch/push_behaviour.json"
    """The JSON to write (an existing file is refused unless --overwrite)."""
    overwrite: bool = False
    """Replace an existing --out file."""
    episodes: int = 50
    """Random-start episodes per run, and for the random actions."""
    seed: int = 0
    """Seed of the starts and of the random actions."""


def episode_stats(observations, start):
    """Per episode: the closest gripper-to-block distance and the block's largest displacement.
    ``observations``: (steps, episodes, obs) of Fetch push (grip, block, block minus grip, ...)."""
    import numpy as np

    closest = np.linalg.norm(observations[..., 6:9], axis=-1).min(axis=0)
    moved = np.linalg.norm(observations[..., 3:6] - start[None, :, 3:6], axis=-1).max(axis=0)
    return closest, moved


def summary(closest, moved, success) -> dict:
    import numpy as np

    return {
        "episodes": int(closest.size),
        "reached_block": float(np.mean(closest < REACHED_M)),
        "block_moved": float(np.mean(moved > MOVED_M)),
        "success": float(np.mean(success)),
        "median_closest_approach_m": float(np.median(closest)),
        "median_block_displacement_m": float(np.median(moved)),
    }


def rollouts(env, act, keys, horizon: int, params=None):
    """Observations (steps, episodes, obs), each episode's first observation and last success;
    with ``params`` (a leading run axis), ``act(params, state, x)`` for each run, episodes after runs."""
    import jax

    from aac_jax.core.evaluate import run_steps

    def one(p, key):
        k_start, k_act = jax.random.split(key)
        first = env.reset(k_start)
        steps = jax.random.split(k_act, horizon)
        last, obs = run_steps(
            env, lambda s, x: act(p, s, x), None, first, lambda s, x, nxt: nxt.obs.observation, xs=steps
        )
        return obs, first.obs.observation, last.success

    episodes = jax.vmap(one, in_axes=(None, 0))
    obs, start, success = jax.jit(episodes if params is None else jax.vmap(episodes, in_axes=(0, None)))(params, keys)
    return obs.swapaxes(-3, -2), start, success


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    try:  # checked before any work: the folder exists, and a file already there is not replaced unasked
        out = files.file_target(args.out, args.overwrite, "--out")
    except BadInput as err:
        script_error(str(err))
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    import jax
    import numpy as np

    from aac_jax.core.evaluate import policy_input
    from aac_jax.run import checkpoint

    program, runs, params = checkpoint.load_actors(args.run_dir, {"physics": "mjx"})
    env, horizon = program.env, program.config.eval_horizon
    keys = jax.random.split(jax.random.PRNGKey(args.seed), args.episodes)
    begin = time.perf_counter()
    rows = []
    random_act = lambda p, state, key: jax.random.uniform(key, (env.action_size,), minval=-1.0, maxval=1.0)  # noqa: E731
    obs, start, success = (np.asarray(x) for x in rollouts(env, random_act, keys, horizon))
    rows.append({"policy": "uniformly random actions", **summary(*episode_stats(obs, start), success)})
    actor = lambda p, state, _: program.agent.policy(p)(policy_input(state))  # noqa: E731
    obs, start, success = (np.asarray(x) for x in rollouts(env, actor, keys, horizon, params))
    for i, run in enumerate(runs):
        stats = summary(*episode_stats(obs[i], start[i]), success[i])
        rows.append({"policy": "trained actor", "run": run, **stats})
        print(f"run {i + 1}/{len(runs)} {run}: {stats}", flush=True)
    with open(os.path.join(args.run_dir, checkpoint.ACTORS_FILE), "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()
    files.write_json(out, {
        "command": "python experiments/fetch_push_behaviour.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "run_dir": args.run_dir, "actors_sha256": digest, "physics": "mjx", "device": jax.devices()[0].device_kind,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "horizon": horizon, "seed": args.seed, "moved_m": MOVED_M, "reached_m": REACHED_M,
        "wall_s": time.perf_counter() - begin, "rows": rows,
    })  # fmt: skip
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
