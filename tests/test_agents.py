"""The agents: SAC on probe problems with known answers, its one update path against an oracle,
TD3 (and DDPG) against a NumPy known answer, and the registry's refusals."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from aac_jax import agents
from aac_jax.agents import networks as nets
from aac_jax.agents.base import LearnBatch, NetworkSpec
from aac_jax.agents.sac import losses
from aac_jax.core.config import Hyperparameters, TrainConfig, traced_hparams
from aac_jax.errors import BadInput


def test_one_step_probe_q_converges_to_reward():
    """A one-step episode with reward +1 and a terminal: both Q heads must learn Q = 1."""
    networks = nets.make_networks((32, 32), 1, "selu", 0.0)
    actor_params, critic_params = nets.init_params(networks, jax.random.PRNGKey(0), 3, 1)
    tx = optax.adam(3e-3)
    opt = tx.init(critic_params)
    x = jnp.ones((64, 3))
    reward = jnp.ones((64,))
    terminated = jnp.ones((64,), bool)

    @jax.jit
    def update(params, opt, key):
        k_a, k_l = jax.random.split(key)
        action = jax.random.uniform(k_a, (64, 1), minval=-1, maxval=1)
        (loss, _), grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
            params, params, actor_params, 0.2, x, action, reward, x, terminated, k_l, 0.99, networks, "huber"
        )
        updates, opt = tx.update(grads, opt)
        return optax.apply_updates(params, updates), opt, loss

    for key in jax.random.split(jax.random.PRNGKey(1), 600):
        critic_params, opt, loss = update(critic_params, opt, key)
    q = nets.twin_q(networks, critic_params, x[:5], jnp.linspace(-1, 1, 5)[:, None])
    np.testing.assert_allclose(np.asarray(q), 1.0, atol=0.03)


def test_discounted_probe_bootstraps_through_non_terminal():
    """Reward 1 forever with gamma 0.5 and no terminal: Q = 1 / (1 - 0.5) = 2."""
    networks = nets.make_networks((32, 32), 1, "selu", 0.0)
    actor_params, critic_params = nets.init_params(networks, jax.random.PRNGKey(2), 3, 1)
    tx = optax.adam(3e-3)
    opt = tx.init(critic_params)
    target = critic_params
    x = jnp.ones((64, 3))

    @jax.jit
    def update(params, target, opt, key):
        k_a, k_l = jax.random.split(key)
        action = jax.random.uniform(k_a, (64, 1), minval=-1, maxval=1)
        (loss, _), grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
            params,
            target,
            actor_params,
            0.0,
            x,
            action,
            jnp.ones(64),
            x,
            jnp.zeros(64, bool),
            k_l,
            0.5,
            networks,
            "mse",
        )
        updates, opt = tx.update(grads, opt)
        params = optax.apply_updates(params, updates)
        return params, optax.incremental_update(params, target, 0.05), opt

    for key in jax.random.split(jax.random.PRNGKey(3), 1500):
        critic_params, target, opt = update(critic_params, target, opt, key)
    q = nets.twin_q(networks, critic_params, x[:3], jnp.zeros((3, 1)))
    np.testing.assert_allclose(np.asarray(q), 2.0, atol=0.05)


def test_log_prob_matches_change_of_variables():
    networks = nets.make_networks((16,), 2, "selu", -0.5)
    actor_params, _ = nets.init_params(networks, jax.random.PRNGKey(0), 5, 2)
    x = jax.random.normal(jax.random.PRNGKey(1), (256, 5))
    key = jax.random.PRNGKey(2)
    action, log_prob = nets.sample_action(networks, actor_params, x, key)
    mean, log_std = networks.actor.apply(actor_params, x)
    u = np.arctanh(np.clip(np.asarray(action), -0.999999, 0.999999))
    std = np.exp(np.asarray(log_std))
    gauss = -0.5 * ((u - np.asarray(mean)) / std) ** 2 - np.log(std) - 0.5 * np.log(2 * np.pi)
    expected = np.sum(gauss - np.log(1 - np.asarray(action) ** 2 + 1e-3), axis=-1)
    np.testing.assert_allclose(np.asarray(log_prob), expected, rtol=1e-3, atol=1e-3)
    assert np.all(np.abs(np.asarray(action)) <= 1)


def test_actor_loss_moves_policy_toward_higher_q():
    """With a critic that prefers a = +1, the actor's mean must move up."""
    networks = nets.make_networks((16,), 1, "selu", -1.0)
    actor_params, critic_params = nets.init_params(networks, jax.random.PRNGKey(0), 2, 1)

    class Preferring:
        def apply(self, params, x, a):
            return a[..., 0] * 10.0

    fake = nets.Networks(networks.actor, Preferring())
    x = jnp.zeros((32, 2))
    tx = optax.adam(1e-2)
    opt = tx.init(actor_params)
    before = float(jnp.mean(nets.deterministic_action(networks, actor_params, x)))
    for key in jax.random.split(jax.random.PRNGKey(1), 100):
        (loss, _), grads = jax.value_and_grad(losses.actor_loss, has_aux=True)(
            actor_params, critic_params, 0.01, x, key, fake
        )
        updates, opt = tx.update(grads, opt)
        actor_params = optax.apply_updates(actor_params, updates)
    after = float(jnp.mean(nets.deterministic_action(networks, actor_params, x)))
    assert after > before + 0.5


def test_twin_critics_are_different_networks():
    networks = nets.make_networks((16,), 2, "selu", 0.0)
    _, critic_params = nets.init_params(networks, jax.random.PRNGKey(0), 5, 2)
    q = nets.twin_q(networks, critic_params, jnp.ones((4, 5)), jnp.ones((4, 2)))
    assert q.shape == (2, 4)
    assert not np.allclose(q[0], q[1])


# ---- the agent protocol: SAC's one update path, TD3 against NumPy, the registry -----------------


def HP():
    """The update tests' settings, traced: larger steps than the defaults, so that one update shows."""
    sac = (("alpha_lr", 3e-3), ("initial_alpha", 0.2))
    hp = traced_hparams(TrainConfig(), Hyperparameters(gamma=0.9, tau=0.05, q_lr=1e-2, actor_lr=2e-2, agent_hyper=sac))
    # scalars as Python floats, so that the NumPy references compute in float64
    return jax.tree.map(lambda v: float(v) if np.ndim(v) == 0 else v, hp)


def learn_batch(key, batch=6, input_size=3, action_size=2):
    k = jax.random.split(key, 5)
    return LearnBatch(
        x=jax.random.normal(k[0], (batch, input_size)),
        action=jax.random.uniform(k[1], (batch, action_size), minval=-1, maxval=1),
        reward=jax.random.normal(k[2], (batch,)),
        next_x=jax.random.normal(k[3], (batch, input_size)),
        terminated=jax.random.uniform(k[4], (batch,)) < 0.3,
    )


def spec(hidden=(16, 16), critic_loss="huber"):
    return NetworkSpec(hidden_sizes=hidden, activation="selu", critic_loss=critic_loss, dtype=None)


def test_sac_update_equals_the_update_with_an_actor_pass_per_loss():
    """SAC's one update path (one actor pass over [s'; s]) against the oracle with a pass per loss."""
    agent = agents.make("sac", (), spec((8,)), 2)
    hp = HP()
    state = agent.init(jax.random.PRNGKey(0), 3, hp)
    batch = learn_batch(jax.random.PRNGKey(1))
    key = jax.random.PRNGKey(2)

    def oracle(sac, batch, key):
        networks = agent.networks
        k_critic, k_actor = jax.random.split(key)
        (_, _), critic_grads = jax.value_and_grad(losses.critic_loss, has_aux=True)(
            sac.critic_params, sac.target_critic_params, sac.actor_params, sac.alpha, batch.x, batch.action,
            batch.reward, batch.next_x, batch.terminated, k_critic, hp.gamma, networks, "huber",
        )  # fmt: skip
        updates, critic_opt = optax.adam(hp.q_lr).update(critic_grads, sac.critic_opt_state, sac.critic_params)
        critic_params = optax.apply_updates(sac.critic_params, updates)
        (_, log_prob), actor_grads = jax.value_and_grad(losses.actor_loss, has_aux=True)(
            sac.actor_params, critic_params, sac.alpha, batch.x, k_actor, networks
        )
        updates, actor_opt = optax.adam(hp.actor_lr).update(actor_grads, sac.actor_opt_state, sac.actor_params)
        actor_params = optax.apply_updates(sac.actor_params, updates)
        alpha_grad = jax.grad(losses.alpha_loss)(sac.alpha, log_prob, -2.0)
        updates, alpha_opt = optax.adam(hp.agent.alpha_lr).update(alpha_grad, sac.alpha_opt_state, sac.alpha)
        target = optax.incremental_update(critic_params, sac.target_critic_params, hp.tau)
        return sac.replace(
            actor_params=actor_params, critic_params=critic_params, target_critic_params=target,
            alpha=optax.apply_updates(sac.alpha, updates), actor_opt_state=actor_opt, critic_opt_state=critic_opt,
            alpha_opt_state=alpha_opt,
        )  # fmt: skip

    got, _ = jax.jit(lambda s, b, k: agent.update(s, b, k, hp))(state, batch, key)
    want = jax.jit(oracle)(state, batch, key)
    for g, w, start in zip(jax.tree.leaves(got), jax.tree.leaves(want), jax.tree.leaves(state)):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-5, atol=1e-6)
    assert any(
        not np.allclose(g, s) for g, s in zip(jax.tree.leaves(got.actor_params), jax.tree.leaves(state.actor_params))
    )


def test_the_flat_optimiser_is_the_same_update_on_one_vector_per_network():
    """flat_optimizer runs Adam and the Polyak average on raveled vectors: after three updates every
    parameter agrees with the per-leaf update to float32 rounding, the moments are one vector per
    network, and the setting is refused when it is not a boolean."""
    per_leaf = agents.make("sac", (), spec((8,)), 2)
    flat = agents.make("sac", (("flat_optimizer", True),), spec((8,)), 2)
    hp = HP()
    states = [a.init(jax.random.PRNGKey(0), 3, hp) for a in (per_leaf, flat)]
    for i in range(3):
        batch, key = learn_batch(jax.random.PRNGKey(10 + i)), jax.random.PRNGKey(20 + i)
        states = [jax.jit(lambda s, b, k, a=a: a.update(s, b, k, hp)[0])(s, batch, key)
                  for a, s in zip((per_leaf, flat), states)]  # fmt: skip
    a, b = states
    for name in ("actor_params", "critic_params", "target_critic_params", "alpha"):
        for x, y in zip(jax.tree.leaves(getattr(a, name)), jax.tree.leaves(getattr(b, name))):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-5, atol=1e-6, err_msg=name)
    moments = [leaf for leaf in jax.tree.leaves(b.critic_opt_state) if leaf.ndim == 1]
    n_critic = sum(leaf.size for leaf in jax.tree.leaves(b.critic_params))
    assert [m.size for m in moments] == [n_critic, n_critic]  # mu and nu, each one vector
    with pytest.raises(ValueError, match="flat_optimizer must be true or false"):
        agents.settings("sac", (("flat_optimizer", "yes"),))


SELU_ALPHA, SELU_SCALE = 1.6732632423543772, 1.0507009873554805


def mlp_forward(layers, x):
    """One hidden SELU layer then a linear one; returns the output and what the backward pass needs."""
    (w0, b0), (w1, b1) = layers
    z = x @ w0 + b0
    h = SELU_SCALE * np.where(z > 0, z, SELU_ALPHA * (np.exp(z) - 1))
    return h @ w1 + b1, (x, z, h)


def mlp_backward(layers, cache, d_out):
    """Gradients of the parameters and of the input, given d(loss)/d(output)."""
    (w0, _), (w1, _) = layers
    x, z, h = cache
    d_h = d_out @ w1.T
    d_z = d_h * SELU_SCALE * np.where(z > 0, 1.0, SELU_ALPHA * np.exp(z))
    grads = [(x.T @ d_z, d_z.sum(0)), (h.T @ d_out, d_out.sum(0))]
    return grads, d_z @ w0.T


def layers_of(params, index=None):
    """A Flax MLP's two Dense layers as NumPy (kernel, bias) pairs (``index``: one of the twin critics)."""
    mlp = params["params"]["MLP_0"]
    pick = (lambda a: np.asarray(a, np.float64)) if index is None else (lambda a: np.asarray(a[index], np.float64))
    return [(pick(mlp[f"Dense_{i}"]["kernel"]), pick(mlp[f"Dense_{i}"]["bias"])) for i in range(2)]


class NumpyAdam:
    """optax.adam's defaults, written out."""

    def __init__(self, lr, shapes):
        self.lr, self.t = lr, 0
        self.m = [np.zeros(s) for s in shapes]
        self.v = [np.zeros(s) for s in shapes]

    def step(self, params, grads):
        self.t += 1
        out = []
        for i, (p, g) in enumerate(zip(params, grads)):
            self.m[i] = 0.9 * self.m[i] + 0.1 * g
            self.v[i] = 0.999 * self.v[i] + 0.001 * g * g
            m_hat, v_hat = self.m[i] / (1 - 0.9**self.t), self.v[i] / (1 - 0.999**self.t)
            out.append(p - self.lr * m_hat / (np.sqrt(v_hat) + 1e-8))
        return out


def flat(layers):
    return [a for pair in layers for a in pair]


def pairs(arrays):
    return [(arrays[0], arrays[1]), (arrays[2], arrays[3])]


@pytest.mark.parametrize("twin", [True, False], ids=["td3", "ddpg"])
def test_td3_updates_match_a_numpy_known_answer(twin):
    """Three TD3 updates (delay 2: the actor and targets move on updates 0 and 2) against the same
    maths in NumPy: smoothed, clipped target actions, the twin minimum (or DDPG's one critic),
    squared-error critics, the actor's ascent on Q_1, Adam and Polyak averaging."""
    settings = (("target_noise", 0.6), ("target_noise_clip", 0.5), ("policy_delay", 2), ("twin_critics", twin))
    agent = agents.make("td3", settings, spec((8,), "mse"), 2)
    hp = HP()
    state = agent.init(jax.random.PRNGKey(3), 3, hp)
    update = jax.jit(lambda s, b, k: agent.update(s, b, k, hp))
    critics = [layers_of(state.critic_params, i) for i in range(2)]
    target_critics = [layers_of(state.critic_params, i) for i in range(2)]
    actor, target_actor = layers_of(state.actor_params), layers_of(state.actor_params)
    shapes = [a.shape for a in flat(actor)]
    critic_adam = [NumpyAdam(hp.q_lr, shapes=[a.shape for a in flat(critics[0])]) for _ in range(2)]
    actor_adam = NumpyAdam(hp.actor_lr, shapes)
    for n in range(3):
        batch = learn_batch(jax.random.PRNGKey(10 + n))
        key = jax.random.PRNGKey(20 + n)
        state, info = update(state, batch, key)
        x, a, r, nx = (np.asarray(v, np.float64) for v in (batch.x, batch.action, batch.reward, batch.next_x))
        done = np.asarray(batch.terminated, np.float64)
        noise = np.clip(0.6 * np.asarray(jax.random.normal(key, a.shape), np.float64), -0.5, 0.5)
        next_a = np.clip(np.tanh(mlp_forward(target_actor, nx)[0]) + noise, -1, 1)
        next_q = [mlp_forward(c, np.concatenate([nx, next_a], -1))[0][:, 0] for c in target_critics]
        y = r + hp.gamma * (1 - done) * (np.minimum(*next_q) if twin else next_q[0])
        for i in range(2 if twin else 1):
            q, cache = mlp_forward(critics[i], np.concatenate([x, a], -1))
            grads, _ = mlp_backward(critics[i], cache, (2 * (q[:, 0] - y) / len(y))[:, None])
            critics[i] = pairs(critic_adam[i].step(flat(critics[i]), flat(grads)))
        pre, actor_cache = mlp_forward(actor, x)
        q1, critic_cache = mlp_forward(critics[0], np.concatenate([x, np.tanh(pre)], -1))
        np.testing.assert_allclose(float(info["actor_loss"]), -q1.mean(), rtol=1e-4, atol=1e-6)
        _, d_input = mlp_backward(critics[0], critic_cache, np.full_like(q1, -1.0 / len(q1)))
        d_pre = d_input[:, x.shape[1] :] * (1 - np.tanh(pre) ** 2)
        if n % 2 == 0:
            actor_grads, _ = mlp_backward(actor, actor_cache, d_pre)
            actor = pairs(actor_adam.step(flat(actor), flat(actor_grads)))
            polyak = lambda new, old: [hp.tau * p + (1 - hp.tau) * o for p, o in zip(flat(new), flat(old))]  # noqa: E731
            target_actor = pairs(polyak(actor, target_actor))
            target_critics = [pairs(polyak(c, t)) for c, t in zip(critics, target_critics)]
        check = lambda got, want: [  # noqa: E731
            np.testing.assert_allclose(g, w, rtol=2e-4, atol=2e-6) for g, w in zip(flat(got), flat(want))
        ]
        check(layers_of(state.actor_params), actor)
        check(layers_of(state.target_actor_params), target_actor)
        for i in range(2):
            check(layers_of(state.critic_params, i), critics[i])
            check(layers_of(state.target_critic_params, i), target_critics[i])
    assert int(state.updates) == 3


def test_td3_acts_inside_the_action_box_with_its_exploration_noise():
    agent = agents.make("td3", (("exploration_noise", 0.5),), spec(), 2)
    state = agent.init(jax.random.PRNGKey(0), 3, HP())
    x = jax.random.normal(jax.random.PRNGKey(1), (2000, 3))
    explore = np.asarray(agent.act(state, x, jax.random.PRNGKey(2)))
    mode = np.asarray(agent.policy(state.actor_params)(x))
    assert np.all(np.abs(explore) <= 1) and np.all(np.abs(mode) <= 1)
    inside = np.abs(mode) < 0.2  # far from the bounds the noise is unclipped: its spread is the setting's
    assert abs(np.std((explore - mode)[inside]) - 0.5) < 0.05


@pytest.mark.parametrize(
    "algo,settings,message",
    [
        ("ppo", (), "unknown algo 'ppo'; valid: sac, td3"),
        ("td3", (("policy_dealy", 2),), "td3 has no setting 'policy_dealy'"),
        ("td3", (("policy_delay", 0),), "policy_delay must be an integer >= 1"),
        ("td3", (("target_noise", -0.1),), "target_noise must be a finite number >= 0"),
        ("sac", (("initial_log_std", 5.0),), r"initial_log_std must be in \[-20, 2\]"),
    ],
)
def test_a_bad_agent_or_setting_is_refused(algo, settings, message):
    with pytest.raises(BadInput, match=message):
        agents.settings(algo, settings)


def test_an_agents_own_hyperparameters_are_traced_checked_and_loaded_from_old_configs():
    """SAC's alpha_lr and initial_alpha are its own Hyper, passed as ``hp.agent``: runs of one
    program differ in them under vmap; the agent checks them; an agent without one refuses any;
    a config saved when they were shared fields loads with them moved (defaults dropped)."""
    from aac_jax.core import config as config_lib

    agent = agents.make("sac", (), spec((8,)), 2)
    hps = [traced_hparams(TrainConfig(), Hyperparameters(agent_hyper=(("initial_alpha", a),))) for a in (0.1, 0.5)]
    states = jax.vmap(agent.init, in_axes=(None, None, 0))(jax.random.PRNGKey(0), 3, config_lib.stack_hparams(hps))
    np.testing.assert_allclose(np.asarray(states.alpha), [0.1, 0.5])
    assert traced_hparams(TrainConfig(algo="td3")).agent == ()
    for algo, overrides, message in [
        ("sac", (("alpha_lr", 0.0),), "alpha_lr must be a finite number > 0"),
        ("sac", (("initial_alpha", -1.0),), "initial_alpha must be a finite number >= 0"),
        ("sac", (("alpha", 1.0),), "sac has no traced hyperparameter 'alpha'; its traced hyperparameters: alpha_lr"),
        ("td3", (("alpha_lr", 1e-3),), "td3 has no traced hyperparameter 'alpha_lr': it has none of its own"),
    ]:
        with pytest.raises(BadInput, match=message):
            config_lib.validate(TrainConfig(algo=algo, hyper=Hyperparameters(agent_hyper=overrides)))
    old = {"hyper": {"q_lr": 1e-3, "alpha_lr": 1e-3, "initial_alpha": 0.2}}
    assert config_lib.from_dict(old).hyper.agent_hyper == (("alpha_lr", 1e-3),)
    assert config_lib.from_dict({**old, "algo": "td3"}).hyper.agent_hyper == ()
    assert config_lib.from_dict({"hyper": {"alpha_lr": 3e-4, "initial_alpha": 0.2}}) == TrainConfig()
