"""The adviser kinds of the authors' 2025 code (anti-windup PI, attitude PI on the rotation group,
pose), jitted and vmapped, against NumPy loops and SciPy's rotations; their specs; Advised."""

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from gymnasium import spaces
from scipy.spatial.transform import Rotation

from aac_jax import envs
from aac_jax.advising import adviser as adviser_lib
from aac_jax.advising import specs as gains_lib
from aac_jax.envs.gymnasium import Advised
from aac_jax.errors import BadInput

DT = 0.04


def antiwindup_reference(kp, ki, sigma, errors, dt=DT):
    """The law in plain NumPy, one step at a time: eps for each row of ``errors`` (e = g_d - g_a)."""
    integral, out = np.zeros(errors.shape[1]), []
    for e in errors:
        if np.linalg.norm(e) < sigma:
            integral = np.clip(integral + e * dt, -sigma, sigma)
        out.append(-kp * e - ki * integral)
    return np.array(out)


def _run(adviser, errors, dt=DT):
    def body(state, e):
        eps, state = adviser.apply(state, e, dt)
        return state, eps

    return jax.lax.scan(body, adviser.init(errors.shape[-1]), errors)[1]


def test_antiwindup_matches_a_numpy_loop_jitted_and_vmapped():
    rng = np.random.default_rng(0)
    # errors that start large (no integration) and decay inside sigma, with noise
    errors = np.exp(-np.arange(200) * 0.03)[:, None] * rng.normal(size=(1, 3)) * 2 + 0.01 * rng.normal(size=(200, 3))
    errors = errors.astype(np.float32)
    specs = [(1.0, 0.3, 0.1), (1.0, 1.0, 0.3), (0.8, 0.5, 0.2)]
    advisers = adviser_lib.stack([adviser_lib.build(("antiwindup", *s)) for s in specs])
    eps = jax.jit(jax.vmap(lambda a: _run(a, jnp.asarray(errors))))(advisers)
    for i, (kp, ki, sigma) in enumerate(specs):
        np.testing.assert_allclose(eps[i], antiwindup_reference(kp, ki, sigma, errors.astype(np.float64)), atol=2e-5)
    # far from the goal nothing integrates: the first steps are the P law exactly
    np.testing.assert_allclose(eps[0, :5], -errors[:5], atol=1e-6)
    # a PI (kd = 0) is the antiwindup adviser that never stops integrating
    pid = _run(adviser_lib.PID(0.8, 0.5, 0.0), jnp.asarray(errors))
    as_kind = adviser_lib.build(gains_lib.Gains(0.8, 0.5, 0.0), gains_lib.AntiWindupGains)
    np.testing.assert_allclose(_run(as_kind, jnp.asarray(errors)), pid, atol=1e-6)


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _scipy(q):  # (w, x, y, z) -> SciPy's scalar-last rotation
    return Rotation.from_quat(np.roll(np.asarray(q, np.float64), -1, axis=-1))


def attitude_reference(kp, ki, sigma, achieved, desired, dt=DT):
    """The attitude law with SciPy's rotations: error = a d^-1 taken the short way, an anti-windup
    PI on its vector part, the shown goal = u a with u = (sqrt(1 - |d|^2), d)."""
    integral, shown = np.zeros(3), []
    for a, d in zip(achieved, desired):
        err = np.roll((_scipy(a) * _scipy(d).inv()).as_quat(canonical=True), 1)  # w >= 0
        v = err[1:]
        if np.linalg.norm(v) < sigma / 2:
            integral = np.clip(integral + v * dt, -sigma / 2, sigma / 2)
        u = -kp * v - ki * integral
        if np.linalg.norm(u) > 1:
            u = u / np.linalg.norm(u)
        u = np.concatenate([[np.sqrt(max(1 - u @ u, 0.0))], u])
        shown.append(np.roll((_scipy(u) * _scipy(a)).as_quat(), 1))
    return np.array(shown)


def _same_attitude(p, q, atol):
    """Equal as rotations: q and -q are one attitude."""
    p, q = np.asarray(p), np.asarray(q)
    sign = np.sign(np.sum(p * q, axis=-1, keepdims=True))
    np.testing.assert_allclose(p, sign * q, atol=atol)


def _show_all(adviser, achieved, desired):
    def body(state, ad):
        shown, state = adviser.show(state, ad[0], ad[1], DT)
        return state, shown

    return jax.lax.scan(body, adviser.init(achieved.shape[-1]), (achieved, desired))[1]


def test_attitude_matches_scipy_rotations_and_takes_the_short_way():
    rng = np.random.default_rng(1)
    desired = np.repeat(_unit(rng, 1), 60, axis=0)
    # the achieved attitude closes in on the goal; every other step its sign flips (same attitude)
    delta = Rotation.from_rotvec(np.linspace(1.0, 0.02, 60)[:, None] * rng.normal(size=(1, 3)))
    achieved = np.roll((delta * _scipy(desired)).as_quat(), 1, axis=1) * np.where(np.arange(60) % 2, -1, 1)[:, None]
    achieved, desired = achieved.astype(np.float32), desired.astype(np.float32)
    specs = [(1.0, 0.3, 0.1), (1.2, 1.0, 0.3), (1.0, 0.0, 0.2)]
    advisers = adviser_lib.stack([adviser_lib.build(("attitude", *s)) for s in specs])
    shown = np.asarray(jax.jit(jax.vmap(lambda a: _show_all(a, achieved, desired)))(advisers))
    np.testing.assert_allclose(np.linalg.norm(shown, axis=-1), 1.0, atol=1e-6)  # unit quaternions
    for i, (kp, ki, sigma) in enumerate(specs):
        _same_attitude(shown[i], attitude_reference(kp, ki, sigma, achieved, desired), atol=2e-5)
    # no adviser (1, 0): the goal itself, its own numbers (not -q), also where the achieved
    # quaternion's sign is flipped
    np.testing.assert_allclose(shown[2], desired, atol=2e-5)
    # every shown quaternion is on the real goal's side
    assert np.all(np.sum(shown * desired, axis=-1) >= 0)


def test_pose_is_antiwindup_on_position_and_attitude_on_the_quaternion():
    rng = np.random.default_rng(2)
    achieved = np.concatenate([rng.normal(size=(30, 3)) * 0.05, _unit(rng, 30)], axis=1).astype(np.float32)
    desired = np.concatenate([np.zeros((30, 3)), np.repeat(_unit(rng, 1), 30, axis=0)], axis=1).astype(np.float32)
    spec = gains_lib.parse_spec("pose:1,0.5,0.2/1,0.3,0.1")
    shown = np.asarray(jax.jit(lambda: _show_all(adviser_lib.build(spec), achieved, desired))())
    eps = antiwindup_reference(1.0, 0.5, 0.2, (desired[:, :3] - achieved[:, :3]).astype(np.float64))
    np.testing.assert_allclose(shown[:, :3], achieved[:, :3] - eps, atol=2e-5)
    _same_attitude(shown[:, 3:], attitude_reference(1.0, 0.3, 0.1, achieved[:, 3:], desired[:, 3:]), atol=2e-5)


@pytest.mark.parametrize(
    "text, label",
    [
        ("antiwindup:1,0.5,0.2", "antiwindup(1,0.5,sigma=0.2)"),
        ("attitude:1,0.3,0.1", "attitude(1,0.3,sigma=0.1)"),
        ("pose:1,0.5,0.2/1,0.3,0.1", "pose(1,0.5,sigma=0.2/1,0.3,sigma=0.1)"),
        ("antiwindup:1,0,0.3", "none (1,0,0)"),
    ],
)
def test_specs_parse_format_and_serialise_back(text, label):
    spec = gains_lib.parse_spec(text)
    assert spec.label == label and gains_lib.parse_spec(gains_lib.format_spec(spec)) == spec
    assert gains_lib.spec_of(list(spec)) == spec  # as JSON saves it


def test_the_pid_is_one_kind_among_the_others():
    """Only its text is special (bare numbers are a PID): it is looked up, read from its tagged JSON
    form, typed and built through the registry as every kind is, and listed with them."""
    from aac_jax.advising import registry
    from aac_jax.advising.kind import Spec

    pid_kind = registry.get("pid")
    assert registry.of_spec(gains_lib.Gains(1.3, 0.1, 0.1)) is pid_kind and pid_kind.spec is gains_lib.Gains
    assert (
        gains_lib.spec_of(["pid", 1.3, 0.1, 0.1])
        == gains_lib.spec_of([1.3, 0.1, 0.1])
        == gains_lib.Gains(1.3, 0.1, 0.1)
    )
    assert gains_lib.parse_spec("pid:1.3,0.1,0.1") == gains_lib.parse_spec("1.3,0.1,0.1")
    for text in ("1.3,0.1,0.1", "antiwindup:1,0.3,0.1", "pose:1,0.5,0.2/1,0.3,0.1"):
        assert isinstance(gains_lib.parse_spec(text), Spec) and gains_lib.AdviserSpec is Spec
    with pytest.raises(BadInput, match=r"known: pid \(no prefix, or pid:\), adaptive, antiwindup"):
        registry.get("spline")


@pytest.mark.parametrize(
    "text, message",
    [
        ("antiwindup:1,0.5", "a antiwindup adviser is"),
        ("antiwindup:1,0.5,0", "sigma > 0"),
        ("attitude:1,x,0.1", "must be numbers"),
        ("pose:1,0.5,0.2,1,0.3,0.1", "pose:kp,ki,sigma/kp,ki,sigma"),
        ("spline:1,2", "unknown adviser kind 'spline'"),
    ],
)
def test_bad_specs_say_why(text, message):
    with pytest.raises(BadInput, match=message):
        gains_lib.parse_spec(text)


def test_kinds_that_cannot_meet_refuse_with_a_reason():
    with pytest.raises(BadInput, match="derivative term"):
        adviser_lib.build_all([gains_lib.Gains(1.3, 0.1, 0.1), gains_lib.parse_spec("antiwindup:1,0.5,0.2")])
    with pytest.raises(BadInput, match="unit-quaternion goal"):
        adviser_lib.build(gains_lib.parse_spec("attitude:1,0.3,0.1")).init(3)
    env = envs.make("mass_spring_damper")
    state = env.reset(jax.random.PRNGKey(0))
    with pytest.raises(BadInput, match="rotation group"):
        env.advise(adviser_lib.build(gains_lib.parse_spec("attitude:1,0.3,0.1")), state.adviser, state.obs)


class _Spin(gymnasium.Env):
    """A goal env whose goal is an attitude: the achieved quaternion turns towards the goal at a
    rate set by the action, short of it by a fixed bias (the steady-state error an adviser removes)."""

    def __init__(self):
        box = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = spaces.Dict({"observation": box, "achieved_goal": box, "desired_goal": box})
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.dt = DT

    def _obs(self):
        q = np.roll(self.q.as_quat(), 1).astype(np.float32)
        return {"observation": q, "achieved_goal": q, "desired_goal": self.goal}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.q = Rotation.from_rotvec([0.4, -0.2, 0.1])
        self.goal = np.array([1.0, 0.0, 0.0, 0.0], np.float32)
        return self._obs(), {}

    def step(self, action):
        self.q = Rotation.from_rotvec(np.asarray(action, np.float64) * self.dt) * self.q
        return self._obs(), 0.0, False, False, {}


def _spin_policy(obs):
    """Turns towards the goal it is shown with a proportional law that stops 0.05 rad short."""
    error = (_scipy(obs["desired_goal"]) * _scipy(obs["achieved_goal"]).inv()).as_rotvec()
    angle = np.linalg.norm(error)
    return np.clip(2.0 * error * max(angle - 0.05, 0.0) / max(angle, 1e-9), -1, 1)


def _final_angle(env):
    obs, _ = env.reset(seed=0)
    for _ in range(300):
        obs, *_ = env.step(_spin_policy(obs))
    return (_scipy(env.unwrapped.goal) * _scipy(obs["achieved_goal"]).inv()).magnitude()


def test_advised_puts_an_attitude_adviser_in_front_of_a_quaternion_goal_policy():
    plain = _final_angle(Advised(_Spin(), gains_lib.parse_spec("attitude:1,0,0.5")))
    advised = Advised(_Spin(), gains_lib.parse_spec("attitude:1,2,0.5"))
    angle = _final_angle(advised)
    assert plain == pytest.approx(0.05, abs=5e-3)  # the policy's own steady-state error
    assert angle < 0.2 * plain  # the integral on the rotation group removes most of it
    np.testing.assert_allclose(np.linalg.norm(advised._advise(advised.env._obs())["desired_goal"]), 1.0, atol=1e-6)


def test_a_kind_of_ones_own_is_one_module_and_one_registration(request):
    """A proportional-only kind, ``p:KP``, defined here as a kind module would be: once registered,
    the text, JSON, label, build, config and flag paths all take it, and nothing else changed."""
    from typing import NamedTuple

    from flax import struct

    from aac_jax.advising import registry as kinds
    from aac_jax.advising.kind import Kind, f32, format_tagged, numbers_of, tagged
    from aac_jax.core import config as config_lib
    from aac_jax.run import flags

    class PGains(NamedTuple):
        kind: str
        kp: float

        @classmethod
        def of(cls, value):
            return cls("p", *numbers_of("p", value, 1, "('p', kp)"))

        @classmethod
        def from_gains(cls, gains):
            if gains[1] or gains[2]:  # a P adviser cannot be a PID with an I or D term: refused, not dropped
                raise BadInput(f"{gains} has an integral or derivative term; a P adviser has none")
            return cls("p", float(gains[0]))

        is_identity = property(lambda self: self.kp == 1.0)
        label = property(lambda self: "none (1,0,0)" if self.is_identity else f"P({self.kp:g})")
        pid = property(lambda self: gains_lib.Gains(self.kp, 0.0, 0.0))

        def with_gains(self, kp, ki, kd, T):
            return self._replace(kp=kp)

    @struct.dataclass
    class PAdviser:
        kp: jax.Array

        def init(self, goal_dim):
            return ()

        def apply(self, state, e, dt):
            return -self.kp * e, state

    kind = Kind("p", PGains, "p:kp", tagged(PGains, "p", "p:kp"), format_tagged, lambda s: PAdviser(*f32(*s[1:])))
    kinds.register(kind)
    request.addfinalizer(lambda: kinds.unregister("p"))  # registered for this test only
    spec = gains_lib.parse_spec("p:2.5")
    assert spec == PGains("p", 2.5) and spec.label == "P(2.5)" and gains_lib.format_spec(spec) == "p:2.5"
    assert gains_lib.spec_of(["p", 2.5]) == spec  # as JSON saves it
    assert flags.parse_spec("p:2.5") == spec  # the CLI's --train-adviser / --eval-adviser value
    assert kinds.forms()["p"] == "p:kp"  # and the flags' help lists it
    adviser = adviser_lib.build(spec)
    eps, _ = adviser.apply(adviser.init(2), jnp.array([0.2, -0.4]), DT)
    np.testing.assert_allclose(eps, [-0.5, 1.0])
    hyper = config_lib.Hyperparameters(train_adviser=spec, eval_advisers=((1, 0, 0), spec))
    hp = config_lib.traced_hparams(config_lib.TrainConfig(hyper=hyper))
    np.testing.assert_allclose(hp.eval_advisers.kp, [1.0, 2.5])  # the PID joined the P kind to batch
    env = envs.make("mass_spring_damper")
    state = env.reset(jax.random.PRNGKey(0), hp.train_adviser)
    stepped = jax.jit(env.step)(state, jnp.zeros(env.action_size), hp.train_adviser)
    error = np.asarray(stepped.obs.desired_goal - stepped.obs.achieved_goal)
    np.testing.assert_allclose(stepped.synthetic_error, -2.5 * error, rtol=1e-5)
    kinds.register(kinds.get("p"))  # the same record again: nothing changes
    with pytest.raises(BadInput, match="already registered"):
        kinds.register(kind._replace(form="p:KP"))

    class Lossy(PGains):  # a from_gains that drops the I and D terms would be labelled as the PID it is not
        @classmethod
        def from_gains(cls, gains):
            return cls("lossy", float(gains[0]))

    with pytest.raises(BadInput, match=r"from_gains\(PID\(1.3,0.1,0.1,T=0.1\)\) gives .* are not the ones given"):
        kinds.register(kind._replace(name="lossy", spec=Lossy))
    assert "lossy" not in kinds.names()


def test_advised_and_build_take_the_same_spec_text_as_the_cli():
    """Advised(env, "1.3,0.1,0.1") once iterated the string ("unknown adviser kind '1'")."""
    from aac_jax.envs.gymnasium import make

    for text, kind in [("1.3,0.1,0.1", gains_lib.Gains), ("pid:1.3,0.1,0.1", gains_lib.Gains),
                       ("antiwindup:1,0.3,0.1", gains_lib.AntiWindupGains)]:  # fmt: skip
        assert isinstance(gains_lib.spec_of(text), kind)
        env = Advised(make("mass_spring_damper"), text)
        env.reset(seed=0)
        assert adviser_lib.is_adviser(env.adviser)
        env.set_adviser(text)
        assert adviser_lib.is_adviser(adviser_lib.build(text))
    assert gains_lib.parse_spec("pid:1.3,0.1,0.1") == gains_lib.parse_spec("1.3,0.1,0.1")
