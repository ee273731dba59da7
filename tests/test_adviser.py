"""The PID adviser against a plain NumPy loop of docs/method.md, the adviser."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax.advising import adviser as adv


def numpy_pid(errors, kp, ki, kd, T, dt, bumpless=False):
    """The authors' discretisation, written out sample by sample (bumpless: the filter starts at the first error)."""
    integral = np.zeros(errors.shape[1])
    filtered = np.array(errors[0], np.float64) if bumpless else np.zeros(errors.shape[1])
    out = []
    for e in errors:
        integral = integral + e * dt
        derivative = (e - filtered) / T
        filtered = filtered + (e - filtered) * dt / T
        out.append(-kp * e - ki * integral - kd * derivative)
    return np.array(out)


def run_shipped(pid, errors, dt):
    def body(state, e):
        eps, state = pid.apply(state, e, dt)
        return state, eps

    _, eps = jax.lax.scan(body, pid.init(errors.shape[1]), jnp.asarray(errors, jnp.float32))
    return np.asarray(eps)


GAIN_SETS = [
    (1.0, 0.0, 0.0, 0.1),
    (1.3, 0.0, 0.0, 0.1),
    (1.3, 0.01, 0.01, 0.1),
    (1.3, 0.1, 0.1, 0.1),
    (2.5, 0.7, 0.3, 0.05),
    (0.4, 1.5, 0.0, 0.3),
]


@pytest.mark.parametrize("gains", GAIN_SETS)
@pytest.mark.parametrize("dt", [0.05, 0.1])
def test_matches_numpy_loop(gains, dt):
    rng = np.random.default_rng(hash((gains, dt)) % 2**32)
    errors = rng.normal(size=(200, 4)).astype(np.float32)
    expected = numpy_pid(errors.astype(np.float64), *gains, dt)
    got = run_shipped(adv.PID(*gains), errors, dt)
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)


def test_many_random_gain_sets_vmapped():
    rng = np.random.default_rng(0)
    gains = np.column_stack(
        [rng.uniform(0, 3, 64), rng.uniform(0, 1, 64), rng.uniform(0, 1, 64), rng.uniform(0.02, 0.5, 64)]
    )
    errors = rng.normal(size=(100, 3)).astype(np.float32)
    pids = adv.PID(gains[:, 0], gains[:, 1], gains[:, 2], gains[:, 3])
    got = jax.vmap(lambda p: jnp.asarray(run_shipped_traced(p, errors, 0.05)))(pids)
    for i in range(64):
        np.testing.assert_allclose(
            np.asarray(got[i]), numpy_pid(errors.astype(np.float64), *gains[i], 0.05), rtol=2e-4, atol=2e-4
        )


def run_shipped_traced(pid, errors, dt):
    def body(state, e):
        eps, state = pid.apply(state, e, dt)
        return state, eps

    return jax.lax.scan(body, pid.init(errors.shape[1]), jnp.asarray(errors))[1]


def test_identity_gives_minus_e_exactly():
    rng = np.random.default_rng(1)
    errors = rng.normal(size=(300, 4)).astype(np.float32) * 10
    got = run_shipped(adv.identity(), errors, 0.05)
    assert np.array_equal(got, -errors)


def test_state_resets_to_zero_and_integral_accumulates():
    pid = adv.PID(1.0, 1.0, 0.0)
    state = pid.init(2)
    assert np.all(np.asarray(state.integral) == 0) and np.all(np.asarray(state.filtered) == 0)
    _, state = pid.apply(state, jnp.array([1.0, -2.0]), 0.1)
    np.testing.assert_allclose(state.integral, [0.1, -0.2], rtol=1e-6)


def test_limits():
    pid = adv.PID(1.0, 10.0, 0.0, integral_limit=0.5, output_limit=2.0)
    state = pid.init(1)
    for _ in range(100):
        eps, state = pid.apply(state, jnp.array([3.0]), 0.1)
    assert float(state.integral[0]) == pytest.approx(0.5)
    assert float(eps[0]) == pytest.approx(-2.0)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(kp=float("nan"), ki=0, kd=0), "finite"),
        (dict(kp=1, ki=float("inf"), kd=0), "finite"),
        (dict(kp=1, ki=0, kd=0, T=0.0), "T must be > 0"),
        (dict(kp=1, ki=0, kd=0, T=-0.1), "T must be > 0"),
        (dict(kp=1, ki=0, kd=0, output_limit=-1.0), "output_limit"),
    ],
)
def test_bad_gains_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        adv.PID(**kwargs)


# ---- any adviser that follows the protocol runs in the env step ------------------------------------
from flax import struct  # noqa: E402


@struct.dataclass
class LeakyIntegral:
    """Not a PID: eps = -(kp e + ki z) with a leaky integral z <- leak z + e dt; memory is one array."""

    kp: jax.Array
    ki: jax.Array
    leak: float = struct.field(pytree_node=False, default=0.9)

    def init(self, goal_dim):
        return jnp.zeros((goal_dim,), jnp.float32)

    def apply(self, z, e, dt):
        z = self.leak * z + e * dt
        return -(self.kp * e + self.ki * z), z


def test_a_non_pid_adviser_runs_through_the_env_step_jitted_and_vmapped():
    from aac_jax import envs

    env = envs.make("mass_spring_damper")
    advisers = LeakyIntegral(kp=jnp.array([1.0, 1.5]), ki=jnp.array([0.0, 0.4]))
    assert isinstance(advisers, adv.Adviser)
    actions = np.random.default_rng(0).uniform(-1, 1, (30, 2)).astype(np.float32)

    def rollout(adviser):
        def body(state, action):
            state = env.step(state, action, adviser)
            return state, (state.synthetic_error, state.obs.achieved_goal, state.obs.desired_goal)

        first = env.eval_reset(0, adviser)
        return jax.lax.scan(body, first, actions)[1], first

    (eps, achieved, desired), first = jax.jit(jax.vmap(rollout))(advisers)
    assert first.adviser.shape == (2, 4)  # the adviser's own memory type, per adviser
    for i, (kp, ki) in enumerate([(1.0, 0.0), (1.5, 0.4)]):
        z = np.zeros(4)
        g0 = np.asarray(first.obs.desired_goal[i]) - np.asarray(first.obs.achieved_goal[i])
        z = 0.9 * z + g0 * env.dt
        for t in range(len(actions)):
            e = np.asarray(desired[i, t]) - np.asarray(achieved[i, t])
            z = 0.9 * z + e * env.dt
            np.testing.assert_allclose(eps[i, t], -(kp * e + ki * z), rtol=1e-5, atol=1e-6)
    # the first adviser is the identity in disguise: its synthetic error is g_a - g_d
    np.testing.assert_allclose(eps[0], achieved[0] - desired[0], atol=1e-6)


# ---- the adaptive PID (AdaptiveGains): the MIT rule on the integral gain ---------------------------
def numpy_adaptive(errors, kp, ki, kd, T, rate, ki_max, dt):
    """The adaptive law written out in NumPy float64, as the module docstring states it."""
    integral = np.zeros(errors.shape[1])
    filtered = np.zeros(errors.shape[1])
    gain = np.full(errors.shape[1], ki, np.float64)
    out, gains = [], []
    for e in errors:
        integral = integral + e * dt
        derivative = (e - filtered) / T
        filtered = filtered + (e - filtered) * dt / T
        if rate > 0:
            gain = np.clip(gain + rate * e * integral * dt, 0.0, ki_max)
        out.append(-kp * e - gain * integral - kd * derivative)
        gains.append(gain.copy())
    return np.asarray(out), np.asarray(gains)


@pytest.mark.parametrize("rate, ki_max", [(0.0, 2.0), (3.0, 2.0), (50.0, 0.4)])
def test_adaptive_matches_numpy_loop_and_rate_zero_is_the_pid(rate, ki_max):
    from aac_jax.advising.specs import ADAPTIVE, AdaptiveGains

    rng = np.random.default_rng(3)
    errors = 0.2 + rng.normal(0, 0.05, (300, 3))  # a persistent positive error
    spec = AdaptiveGains(ADAPTIVE, 1.3, 0.1, 0.1, 0.1, rate, ki_max)
    adaptive = adv.build(spec)
    assert isinstance(adaptive, adv.AdaptivePIDAdviser) and isinstance(adaptive, adv.Adviser)
    step = jax.jit(adaptive.apply)
    memory, eps, gains = adaptive.init(3), [], []
    for e in errors:
        out, memory = step(memory, jnp.asarray(e, jnp.float32), 0.05)
        eps.append(np.asarray(out))
        gains.append(np.asarray(memory.ki))
    want, want_gains = numpy_adaptive(errors, 1.3, 0.1, 0.1, 0.1, rate, ki_max, 0.05)
    np.testing.assert_allclose(np.asarray(eps), want, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(np.asarray(gains), want_gains, rtol=1e-4, atol=1e-6)
    if rate == 0:
        pid = adv.PID(1.3, 0.1, 0.1)
        memory, state = adaptive.init(3), pid.init(3)
        for e in errors:
            a, memory = step(memory, jnp.asarray(e, jnp.float32), 0.05)
            b, state = pid.apply(state, jnp.asarray(e, jnp.float32), 0.05)
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-7)
    else:
        assert np.all(want_gains[-1] > 0.1)  # a persistent positive error raised Ki


def test_mixed_specs_build_as_one_kind_and_vmap():
    from aac_jax.advising.specs import parse_spec

    specs = [(1, 0, 0), (1.3, 0.1, 0.1), parse_spec("adaptive:1.3,0.1,0.1,0.1,5,1")]
    assert adv.common_kind(specs).__name__ == "AdaptiveGains"
    batch = adv.stack(adv.build_all(specs))
    np.testing.assert_array_equal(np.asarray(batch.rate), [0.0, 0.0, 5.0])
    e = jnp.full((3, 2), 0.3)
    memory = jax.vmap(lambda a: a.init(2))(batch)
    eps, _ = jax.vmap(lambda a, m, x: a.apply(m, x, 0.1))(batch, memory, e)
    np.testing.assert_allclose(np.asarray(eps[0]), -0.3, rtol=1e-6)  # the identity, built adaptive
    assert adv.common_kind([(1, 0, 0), (2, 0, 0)]).__name__ == "Gains"
    with pytest.raises(ValueError, match="one kind"):
        adv.stack([adv.PID(1, 0, 0), adv.build(parse_spec("adaptive:1,0,0"))])


@pytest.mark.parametrize("gains", GAIN_SETS[2:])
def test_a_bumpless_start_matches_numpy_and_removes_the_first_kick(gains):
    errors = np.random.default_rng(4).normal(size=(100, 3)).astype(np.float32)
    expected = numpy_pid(errors.astype(np.float64), *gains, 0.05, bumpless=True)
    got = run_shipped(adv.PID(*gains, bumpless=True), errors, 0.05)
    np.testing.assert_allclose(got, expected, rtol=1e-4, atol=1e-4)
    kp, ki, kd, T = gains
    e0 = errors[0]
    paper = run_shipped(adv.PID(*gains), errors[:1], 0.05)[0]
    np.testing.assert_allclose(
        paper, -(kp + ki * 0.05 + kd / T) * e0, rtol=1e-5
    )  # the kick: g_a + 2.3 e at (1.3, 0.1, 0.1)
    np.testing.assert_allclose(got[0], -(kp + ki * 0.05) * e0, rtol=1e-5)  # no derivative on the first step
    batched = jax.vmap(lambda e: run_shipped_jit(adv.PID(*gains, bumpless=True), e))(jnp.stack([errors, -errors]))
    np.testing.assert_allclose(np.asarray(batched[0]), got, rtol=1e-5, atol=1e-6)


def run_shipped_jit(pid, errors):
    def body(state, e):
        eps, state = pid.apply(state, e, 0.05)
        return state, eps

    return jax.lax.scan(body, pid.init(errors.shape[1]), errors)[1]
