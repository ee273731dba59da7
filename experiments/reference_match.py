"""How closely each env follows its independent reference, measured (the tests only bound it).

* mass-spring-damper: a NumPy RK4 of ``m a = f - c v - k x`` (tests/test_mass_spring_damper.py), 50 steps;
* robot_arm (paper): a NumPy RK4 of ``th'' = u - th'`` and the analytic forward kinematics
  (tests/test_robot_arm.py), 50 steps;
* quadcopter: rlschool's QuadrotorSim under the same voltages, 1 s (20 control steps,
  1,000 internal steps), 3 seeds (tests/test_quadcopter.py).

All with random actions / voltages; writes the worst absolute deviation of each quantity.

    python experiments/reference_match.py --out results/reference_match.json
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax import envs
from aac_jax.cli import parse_script
from aac_jax.envs import quadcopter as quad
from aac_jax.files import write_json
from aac_jax.xla import cpu_backend

TESTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests")


def _test_module(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(TESTS, f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def mass_spring_damper(steps=50) -> dict:
    ref = _test_module("test_mass_spring_damper")
    env = envs.make("mass_spring_damper")
    step = jax.jit(env.step)
    state = env.reset(jax.random.PRNGKey(0))
    s = np.asarray(state.obs.observation, np.float64)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(steps):
        f = rng.uniform(-1, 1, 2)
        state = step(state, jnp.asarray(f, jnp.float32))
        s = ref.rk4_reference(s, f, env.dt)
        worst = max(worst, float(np.max(np.abs(np.asarray(state.obs.observation) - s))))
    return {"reference": "NumPy RK4", "steps": steps, "max_abs_state_error": worst}


def robot_arm(steps=50) -> dict:
    ref = _test_module("test_robot_arm")
    env = envs.make("robot_arm")
    step = jax.jit(env.step)
    state = env.reset(jax.random.PRNGKey(0))
    obs = np.asarray(state.obs.observation)
    q = np.arctan2(obs[3:6], obs[:3])
    v = np.asarray(obs[6:9], np.float64)
    rng = np.random.default_rng(0)
    worst_state, worst_fk = 0.0, 0.0
    for _ in range(steps):
        u = rng.uniform(-1, 1, 3)
        state = step(state, jnp.asarray(u, jnp.float32))
        q, v = ref.rk4_reference(q, v, u, env.dt)
        obs = np.asarray(state.obs.observation)
        worst_state = max(worst_state, float(np.max(np.abs(obs - np.concatenate([np.cos(q), np.sin(q), v])))))
        worst_fk = max(worst_fk, float(np.max(np.abs(np.asarray(state.obs.achieved_goal) - ref.numpy_fk(q)))))
    return {
        "reference": "NumPy RK4 + analytic FK",
        "steps": steps,
        "max_abs_state_error": worst_state,
        "max_abs_end_effector_error": worst_fk,
    }


def quadcopter(seeds=(0, 1, 2)) -> dict:
    ref = _test_module("test_quadcopter")
    env = envs.make("quadcopter")
    run_voltages = jax.jit(env.run_voltages)
    rotation = jax.jit(quad._rotation)
    worst = {"rotor_speed": 0.0, "body_rates": 0.0, "rotation_matrix": 0.0, "world_velocity": 0.0}
    for seed in seeds:
        phys, sim = ref.fly_both(env, run_voltages, seed)
        pairs = {
            "rotor_speed": (phys.rotor_speed, sim.propeller_angular_velocity),
            "body_rates": (phys.data.qvel[3:6], sim.body_angular_velocity),
            "rotation_matrix": (rotation(phys.data.qpos[3:7]), sim.rotation_matrix),
            "world_velocity": (phys.data.qvel[:3], sim.global_velocity),
        }
        for name, (ours, theirs) in pairs.items():
            worst[name] = max(worst[name], float(np.max(np.abs(np.asarray(ours) - np.asarray(theirs)))))
    return {
        "reference": "rlschool QuadrotorSim, same voltages",
        "seconds": 1.0,
        "seeds": list(seeds),
        **{f"max_abs_{k}_error": v for k, v in worst.items()},
    }


@dataclasses.dataclass(frozen=True)
class Args:
    """Match the envs against their references."""

    out: str = "results/reference_match.json"
    """JSON file to write."""


def main(argv=None):
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, argv, __doc__)
    result = {"mass_spring_damper": mass_spring_damper(), "robot_arm": robot_arm(), "quadcopter": quadcopter()}
    for name, row in result.items():
        print(name, {k: (f"{v:.2e}" if isinstance(v, float) else v) for k, v in row.items()})
    write_json(args.out, result)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
