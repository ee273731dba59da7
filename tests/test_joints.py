"""The closed-form joint physics of the mass-spring-damper and the arm against mjx.step."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aac_jax import envs


def _rollout(env, state, actions):
    def body(s, a):
        nxt = env.step(s, a)
        return nxt, jnp.concatenate([nxt.data.qpos, nxt.data.qvel])

    return jax.jit(lambda s: jax.lax.scan(body, s, actions)[1])(state)


@pytest.mark.parametrize(
    "name, overrides, tolerance",
    [
        ("mass_spring_damper", {}, 1e-5),
        ("mass_spring_damper", {"mass": 2.0, "damping": 0.1, "stiffness": 1.0, "force_limit": 0.5}, 1e-5),
        ("robot_arm", {}, 1e-4),  # the closed form leaves out the MJCF links' 1e-6 kg
    ],
)
def test_closed_form_equals_mjx_step(name, overrides, tolerance):
    closed, reference = (envs.make(name, physics=p, **overrides) for p in ("closed_form", "mjx"))
    start = closed.reset(jax.random.PRNGKey(1))
    actions = jax.random.uniform(jax.random.PRNGKey(2), (1000, closed.action_size), minval=-1.0, maxval=1.0)
    got, want = _rollout(closed, start, actions), _rollout(reference, start, actions)
    assert float(jnp.max(jnp.abs(want))) > 0.5  # it moved
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=tolerance)


def test_physical_arm_steps_with_mjx_and_bad_physics_is_refused():
    assert envs.make("robot_arm", variant="physical").physics == "mjx"
    with pytest.raises(ValueError, match="physics must be one of closed_form, mjx"):
        envs.make("mass_spring_damper", physics="euler")


def test_closed_form_step_is_a_few_fused_kernels():
    """The point of the closed form: XLA fuses the whole control step (mjx.step is ~100 kernels)."""
    counts = {}
    for physics in ("closed_form", "mjx"):
        env = envs.make("mass_spring_damper", physics=physics)
        state = env.reset(jax.random.PRNGKey(0))
        text = jax.jit(env._physics_step).lower(state.data, jnp.zeros(2)).compile().as_text()
        counts[physics] = text.count(" fusion(")
    assert counts["closed_form"] <= 3 and counts["mjx"] > 50, counts
