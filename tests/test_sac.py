"""SAC on probe problems with known answers."""

import jax
import jax.numpy as jnp
import numpy as np
import optax

from aac_jax.core.sac import losses
from aac_jax.core.sac import networks as nets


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
