"""The MJX quadcopter against rlschool's QuadrotorSim (the authors' simulator) as an oracle."""

import importlib.util
import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs
from aac_jax.advising.attitude import rotation_matrix
from aac_jax.envs import quadcopter as quad


def load_rlschool():
    """rlschool's package __init__ imports gym; load the simulator module file alone."""
    spec = importlib.util.find_spec("rlschool")
    if spec is None:
        pytest.fail("rlschool (the test oracle) is not installed: install aac-jax[dev]")
    folder = os.path.join(spec.submodule_search_locations[0], "quadrotor")
    module_spec = importlib.util.spec_from_file_location(
        "rlschool_quadrotorsim", os.path.join(folder, "quadrotorsim.py")
    )
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return module, os.path.join(folder, "config.json")


@pytest.fixture(scope="module")
def env():
    return envs.make("quadcopter")


@pytest.fixture(scope="module")
def run_voltages(env):
    return jax.jit(env.run_voltages)


def test_authors_constants_are_rlschools():
    _, config_path = load_rlschool()
    cfg = json.load(open(config_path))
    c = quad.DEFAULT_CONFIG
    k = quad.resolve(c)
    assert k.mass == float(cfg["quality"])
    assert k.inertia == (cfg["inertia"]["xx"], cfg["inertia"]["yy"], cfg["inertia"]["zz"])
    assert c.force_drag == (cfg["drag"]["f_xx"], cfg["drag"]["f_yy"], cfg["drag"]["f_zz"])
    assert c.moment_drag == (cfg["drag"]["m_xx"], cfg["drag"]["m_yy"], cfg["drag"]["m_zz"])
    assert c.thrust_coeffs == tuple(float(v) for v in cfg["thrust"]["CT"])
    assert (c.motor_mm, c.motor_jm, c.motor_ra, c.motor_phi) == tuple(
        float(cfg["thrust"][n]) for n in ("Mm", "Jm", "RA", "phi")
    )
    assert c.voltage_limits == (cfg["electric"]["min_voltage"], cfg["electric"]["max_voltage"])
    assert c.internal_dt == cfg["precision"]


def fly_both(env, run_voltages, seed: int, steps: int = 20):
    """Our quadcopter and rlschool's QuadrotorSim from the same start (velocities drawn with
    ``seed``) under the same random voltages for ``steps`` control steps: (our physics, the sim).
    experiments/reference_match.py reports the same comparison."""
    module, config_path = load_rlschool()
    sim = module.QuadrotorSim()
    sim.get_config(config_path)
    rng = np.random.default_rng(seed)
    v0 = rng.uniform(-2, 2, 3).astype(np.float32)
    w0 = rng.uniform(-5, 5, 3).astype(np.float32)
    sim._zero_state()
    sim.global_velocity = v0.copy()
    sim.body_angular_velocity = w0.copy()
    sim._restore_state(sim._save_state())
    phys = env._physics(jnp.asarray(v0), jnp.asarray(w0))
    for _ in range(steps):
        volts = rng.uniform(3.0, 7.0, 4).astype(np.float32)
        sim.step(volts, env.dt)
        phys = run_voltages(phys, jnp.asarray(volts))
    return phys, sim


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_rlschool_under_the_same_voltages(env, run_voltages, seed):
    """Same start and voltage sequence for 1 s (20 control steps, 1,000 internal steps).

    Tolerances: body rates and rotor speeds 1e-3; orientation 1e-2 and world velocity
    3e-2 (rlschool integrates an unnormalised rotation matrix, MuJoCo a unit quaternion).
    """
    phys, sim = fly_both(env, run_voltages, seed)
    rotation = jax.jit(rotation_matrix)
    np.testing.assert_allclose(phys.rotor_speed, sim.propeller_angular_velocity, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(phys.data.qvel[3:6], sim.body_angular_velocity, atol=1e-3)
    np.testing.assert_allclose(rotation(phys.data.qpos[3:7]), sim.rotation_matrix, atol=1e-2)
    np.testing.assert_allclose(phys.data.qvel[:3], sim.global_velocity, atol=3e-2)


def test_paper_accelerometer_is_rotated_gravity_and_px4_reads_specific_force(env):
    state = jax.jit(env.step)(env.eval_reset(0), jnp.zeros(4))
    rotation = rotation_matrix(state.data.data.qpos[3:7])
    np.testing.assert_allclose(state.obs.observation[3:6], rotation.T @ jnp.array([0.0, 0.0, -9.8]), atol=1e-5)
    heavy = envs.make("quadcopter", variant="px4_1400g")
    phys = heavy._physics(jnp.zeros(3), jnp.zeros(3))
    hover = quad.hover_voltage(heavy.config, heavy.constants.mass)
    run = jax.jit(heavy.run_voltages)
    for _ in range(40):  # spin the rotors up to hover
        phys = run(phys, jnp.full(4, hover))
    observation, _ = heavy._observe(phys)
    # a true accelerometer at (near) hover reads about +g along body z, not rlschool's -g
    assert float(observation[5]) == pytest.approx(9.8, abs=1.0)
    assert abs(float(observation[3])) < 0.5 and abs(float(observation[4])) < 0.5


def test_hover_voltage_holds_the_paper_quad():
    env = envs.make("quadcopter")
    phys = env._physics(jnp.zeros(3), jnp.zeros(3))
    hover = quad.hover_voltage(env.config, env.constants.mass)
    assert hover == pytest.approx(5.0, abs=0.05)  # the authors' collective offset is the hover voltage
    step = jax.jit(env.run_voltages)
    speeds = []
    for _ in range(60):
        phys = step(phys, jnp.full(4, hover))
        speeds.append(float(phys.data.qvel[2]))
    # it sinks while the rotors spin up from rest, then the hover thrust stops the fall
    assert speeds[-1] > 0.25 * min(speeds)
    assert abs(speeds[-1] - speeds[-2]) < 0.05
    np.testing.assert_allclose(phys.rotor_speed, phys.rotor_speed[0], rtol=1e-6)


def test_controller_tracks_vertical_speed(env):
    step = jax.jit(env.step)
    state = env.eval_reset(1)
    for _ in range(100):
        state = step(state, jnp.array([0.5, 0.0, 0.0, 0.0]))
    # the collective loop acts on the body-frame vertical speed (obs[2])
    assert float(state.obs.observation[2]) == pytest.approx(1.0, abs=0.3)


def test_reward_and_success_hand_worked():
    g = np.array([0.5, -0.2, 0.1], np.float32)
    v = g + np.array([0.3, 0.4, 0.0], np.float32)  # error 0.5
    assert float(quad.compute_reward(v, g, np.zeros(4), np.zeros(12))) == pytest.approx(-0.5 * 0.05)
    near = g + np.array([0.03, 0.0, 0.0], np.float32)
    assert bool(quad.is_success(near, g))
    assert float(quad.compute_reward(near, g, np.zeros(4), np.zeros(12))) == pytest.approx(50 - 0.03 * 0.05, abs=1e-5)
    assert not bool(quad.is_failure(np.full(12, 1e3, np.float32)))


def test_reset_distribution_and_eval_set(env):
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), 1000))
    v = np.asarray(states.obs.achieved_goal)
    assert np.all(np.abs(v) <= 2.0) and (v > 0).mean() == pytest.approx(0.5, abs=0.05)
    rates = np.asarray(states.obs.observation[:, 6:9])
    assert np.all(np.abs(rates) <= 5.0) and np.abs(rates).max() > 4.0
    assert np.all(np.abs(np.asarray(states.obs.desired_goal)) <= 1.0)
    assert np.all(np.asarray(states.data.rotor_speed) == 0)
    np.testing.assert_array_equal(env.eval_goals, envs.make("quadcopter").eval_goals)


def test_unknown_variant():
    with pytest.raises(ValueError, match="valid variants: paper, px4_1400g"):
        envs.make("quadcopter", variant="x500")


@pytest.mark.parametrize("variant", ["paper", "px4_1400g"])
def test_closed_form_rigid_body_equals_mjx_step(variant):
    """The default closed-form free-body step against MuJoCo's own (mjx.step) on one trajectory
    of random actions: 40 control steps = 2,000 internal steps, tumbling rates included."""
    fast = envs.make("quadcopter", variant=variant)
    reference = envs.make("quadcopter", variant=variant, rigid_body="mjx")
    assert fast.config.rigid_body == "closed_form"
    state_fast = state_ref = fast.reset(jax.random.PRNGKey(3))
    actions = jax.random.uniform(jax.random.PRNGKey(4), (40, 4), minval=-1.0, maxval=1.0)
    step_fast, step_ref = jax.jit(fast.step), jax.jit(reference.step)
    worst = 0.0
    for action in actions:
        state_fast, state_ref = step_fast(state_fast, action), step_ref(state_ref, action)
        for a, b in (
            (state_fast.data.data.qpos, state_ref.data.data.qpos),
            (state_fast.data.data.qvel, state_ref.data.data.qvel),
            (state_fast.obs.observation, state_ref.obs.observation),
        ):
            worst = max(worst, float(jnp.max(jnp.abs(a - b))))
    assert float(jnp.max(jnp.abs(state_ref.data.data.qvel[3:6]))) > 0.1  # it did rotate
    assert worst < 1e-4, worst
    np.testing.assert_allclose(float(state_fast.data.data.time), float(state_ref.data.data.time), rtol=1e-4)


def test_unknown_rigid_body():
    with pytest.raises(ValueError, match="rigid_body"):
        envs.make("quadcopter", rigid_body="euler")
