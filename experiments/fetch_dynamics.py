"""Where MJX Fetch and Gymnasium-Robotics part: the residual of reach, taken apart and written down.

XLA_FLAGS=--xla_cpu_use_fusion_emitters=false python experiments/fetch_dynamics.py --out results/fetch/dynamics.json

Three trajectories of FetchReach under the same random actions from Gymnasium-Robotics' own
reset: Gymnasium-Robotics itself, MuJoCo's C solver on this project's model (float64), and MJX
on this project's model (float32, and float64 with ``--x64``).  Their pairwise gaps separate
what the model changes cost (C on our model against Gymnasium-Robotics) from what MJX's step
costs (MJX against C on the same model).  Then, from one identical state, the parts of one
physics step of both solvers, down to the weld's reference acceleration ``aref``, MuJoCo's
documented ``-b * J qvel - k * imp * pos`` against what each solver computes.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os

import numpy as np

from aac_jax.cli import parse_script
from aac_jax.files import write_json
from aac_jax.xla import cpu_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def reference():
    """tests/fetch_reference.py, the tests' own reference, loaded by path."""
    spec = importlib.util.spec_from_file_location("fetch_reference", os.path.join(ROOT, "tests", "fetch_reference.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def jax_device() -> str:
    """The device MJX ran on (its kind, e.g. "NVIDIA H100 80GB HBM3" or "cpu")."""
    import jax

    return jax.devices()[0].device_kind


def three_way(episodes: int, steps: int, physics: str = "mjx") -> dict:
    """Per-step gripper gaps (m) of the three trajectories, (episodes, steps) each."""
    import jax
    import jax.numpy as jnp
    import mujoco

    import aac_jax.envs as envs
    from aac_jax.envs import fetch, fetch_model, robotics

    ref = reference()
    env = envs.make("fetch_reach", physics=physics)
    gym_env = robotics.make(fetch.GYMNASIUM_IDS["fetch_reach"]).unwrapped
    step = jax.jit(env.step)
    start = jax.jit(env.start_from_state)
    m, gb = env.mj_model, env._gripper_body
    gaps = {"mjx_vs_gymnasium": [], "c_ours_vs_gymnasium": [], "mjx_vs_c_ours": []}
    for episode in range(episodes):
        obs, _ = gym_env.reset(seed=episode)
        state = start(*ref.copied_state(env, gym_env), obs["desired_goal"])
        c = mujoco.MjData(m)
        c.qpos[:], c.qvel[:] = ref.copied_state(env, gym_env)
        mujoco.mj_forward(m, c)
        rng = np.random.default_rng(episode)
        rows = {k: [] for k in gaps}
        for _ in range(steps):
            action = rng.uniform(-1, 1, 4).astype(np.float32)
            state = step(state, jnp.asarray(action))
            obs, *_ = gym_env.step(action)
            c.mocap_pos[0] = c.xpos[gb] + 0.05 * action[:3].astype(np.float64)
            c.mocap_quat[0] = c.xquat[gb] + fetch_model.GRIPPER_ROTATION
            mujoco.mj_step(m, c, nstep=env.config.n_substeps)
            c.qpos[env._finger_qpos] = 0.0  # reach blocks the gripper, as the env does
            mujoco.mj_forward(m, c)
            ours, theirs, c_grip = (
                np.asarray(state.obs.achieved_goal),
                obs["achieved_goal"],
                c.site_xpos[env._grip_site],
            )
            rows["mjx_vs_gymnasium"].append(float(np.linalg.norm(ours - theirs)))
            rows["c_ours_vs_gymnasium"].append(float(np.linalg.norm(c_grip - theirs)))
            rows["mjx_vs_c_ours"].append(float(np.linalg.norm(ours - c_grip)))
        for k in gaps:
            gaps[k].append(rows[k])
    return {k: np.asarray(v) for k, v in gaps.items()}


def one_state(substeps: int, physics: str = "mjx") -> dict:
    """Both solvers from one identical float64 state (the settled start, one random action's mocap
    pose, ``substeps`` physics steps taken by each): the largest difference of each quantity, and
    the weld's reference acceleration against MuJoCo's documented formula.  On the warp backend
    (``physics="mjx-warp"``, float32 only) the public quantities alone: its constraint rows are laid
    out by world and padded, not as C's."""
    import jax
    import jax.numpy as jnp
    import mujoco

    import aac_jax.envs as envs
    from aac_jax.envs import fetch_model

    mjx = reference().mjx
    env = envs.make("fetch_reach", physics=physics)
    m = env.mj_model
    warp = physics == "mjx-warp"
    model = env.mjx_model
    c = mujoco.MjData(m)
    c.qpos[:], c.qvel[:] = env.settled.qpos, env.settled.qvel
    mujoco.mj_forward(m, c)
    action = np.random.default_rng(0).uniform(-1, 1, 4)
    gb = env._gripper_body
    c.mocap_pos[0] = c.xpos[gb] + 0.05 * action[:3]
    c.mocap_quat[0] = c.xquat[gb] + fetch_model.GRIPPER_ROTATION
    mujoco.mj_forward(m, c)
    x = (env._warp_data if warp else mjx.make_data(model)).replace(qpos=jnp.asarray(c.qpos), qvel=jnp.asarray(c.qvel),
                                     mocap_pos=jnp.asarray(c.mocap_pos), mocap_quat=jnp.asarray(c.mocap_quat))  # fmt: skip
    stepped = jax.jit(lambda d: mjx.step(model, d))
    for _ in range(substeps):
        mujoco.mj_step(m, c)
        x = stepped(x)
    mujoco.mj_forward(m, c)
    x = jax.jit(lambda d: mjx.forward(model, d))(x)

    def largest(a, b):
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        return {
            "abs": float(np.max(np.abs(a - b))),
            "rel": float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)),
        }

    public = {
        "qfrc_smooth": largest(x.qfrc_smooth, c.qfrc_smooth),
        "qacc": largest(x.qacc, c.qacc),
        "qvel_after": largest(x.qvel, c.qvel),
    }
    if warp:
        return {"substeps": substeps, "physics": physics, "dtype": str(x.qpos.dtype), **public}
    impl = getattr(x, "_impl", x)
    n = int(c.nefc)
    kbip = c.efc_KBIP[: 4 * n].reshape(n, 4)

    def documented(vel, pos, margin):  # MuJoCo's reference acceleration, from a solver's own rows
        return -kbip[:, 1] * vel - kbip[:, 0] * kbip[:, 2] * (pos - margin)

    c_documented = documented(c.efc_vel[:n], c.efc_pos[:n], c.efc_margin[:n])
    x_vel = np.asarray(impl.efc_J)[:n] @ np.asarray(x.qvel)
    x_documented = documented(x_vel, np.asarray(impl.efc_pos)[:n], np.asarray(impl.efc_margin)[:n])
    weld = [i for i in range(n) if c.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY]
    return {
        "substeps": substeps,
        "physics": physics,
        "dtype": str(x.qpos.dtype),
        "qfrc_smooth": public["qfrc_smooth"],
        "efc_pos": largest(np.asarray(impl.efc_pos)[:n], c.efc_pos[:n]),
        "efc_vel": largest(x_vel, c.efc_vel[:n]),
        "weld_aref_c_vs_documented": largest(c.efc_aref[weld], c_documented[weld]),
        "weld_aref_mjx_vs_documented": largest(np.asarray(impl.efc_aref)[weld], x_documented[weld]),
        "weld_aref_mjx_vs_c": largest(np.asarray(impl.efc_aref)[weld], c.efc_aref[weld]),
        "efc_force": largest(np.asarray(impl.efc_force)[:n], c.efc_force[:n]),
        "qacc": public["qacc"],
        "qvel_after": public["qvel_after"],
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """The reach residual taken apart: model changes, MJX's step, and the weld's reference acceleration."""

    episodes: int = 3
    """Paired reach episodes."""
    steps: int = 50
    """Steps per episode (Gymnasium-Robotics' episode)."""
    x64: bool = False
    """Run MJX in float64 (JAX's x64 mode), to tell precision from method (the JAX backend only)."""
    physics: str = "mjx"
    """The MJX backend: mjx or mjx-warp (a CUDA GPU with warp-lang)."""
    out: str = "results/fetch/dynamics.json"
    """JSON file to write."""


def main(argv=None):
    args = parse_script(Args, argv, __doc__)
    cpu_backend.configure()
    if args.x64 and args.physics != "mjx":
        raise SystemExit(f"--x64 is for the JAX backend: {args.physics} steps in float32")
    if args.x64:
        import jax

        jax.config.update("jax_enable_x64", True)
    gaps = three_way(args.episodes, args.steps, args.physics)
    states = [one_state(k, args.physics) for k in (0, 1, 2)]
    result = {
        "physics": args.physics,
        "device": jax_device(),
        "episodes": args.episodes,
        "steps": args.steps,
        "mjx_precision": "float64" if args.x64 else "float32",
        "gaps_m": {
            name: {
                "after_one_step_max": float(g[:, 0].max()),
                "max": float(g.max()),
                "final_median": float(np.median(g[:, -1])),
            }
            for name, g in gaps.items()
        },
        "one_state": states,
    }
    write_json(args.out, result)
    for name, g in result["gaps_m"].items():
        print(
            f"{name}: {g['after_one_step_max'] * 1e3:.2f} mm after one step, {g['max'] * 1e3:.2f} mm at most over {args.steps}"
        )
    for s in states:
        weld = (
            f", weld aref C vs documented rel {s['weld_aref_c_vs_documented']['rel']:.1e}, MJX vs documented "
            f"{s['weld_aref_mjx_vs_documented']['rel']:.1e}"
            if "weld_aref_c_vs_documented" in s
            else ""
        )
        print(f"after {s['substeps']} substep(s) from one state: qacc rel {s['qacc']['rel']:.1e}{weld}")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
