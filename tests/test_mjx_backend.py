"""The MJX backend setting (envs/mjx_backend.py): the warp backend refused where it cannot run, its
buffers sized from the model (checked against the contacts and constraint rows MuJoCo's C engine
makes), and a physics overflow that stops a training run instead of going on with contacts dropped."""

import textwrap

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import TINY_CLI

from aac_jax import envs
from aac_jax.envs import mjx_backend
from aac_jax.errors import BadInput


def test_the_warp_backend_is_refused_in_one_line_where_there_is_no_cuda():
    with pytest.raises(BadInput) as refused:
        envs.make("fetch_push", physics="mjx-warp")
    text = str(refused.value)
    assert "\n" not in text and "physics=mjx-warp runs on a CUDA GPU" in text and "no CUDA device" in text


@pytest.mark.parametrize(
    "name, extra", [("mass_spring_damper", {}), ("robot_arm", {}), ("robot_arm", {"variant": "physical"})]
)
def test_every_mjx_env_has_the_setting_and_refuses_warp_here(name, extra):
    """The joint-chain envs take physics=mjx-warp too (contact-free: nothing of warp's can run out)."""
    with pytest.raises(BadInput, match="physics=mjx-warp runs on a CUDA GPU"):
        envs.make(name, physics="mjx-warp", **extra)
    assert "mjx-warp" in envs.make(name, **extra).config_choices["physics"]


def test_an_unknown_backend_is_refused_with_the_choices():
    with pytest.raises(BadInput, match="mjx-warp"):
        envs.make("fetch_push", physics="warp")


def test_the_cli_refuses_the_warp_backend_on_a_cpu_with_exit_2_and_no_output(tmp_path, cli_in_process):
    out = tmp_path / "run"
    done = cli_in_process("train", "--env", "fetch_reach", "--env-set", "physics=mjx-warp", "--out", str(out))
    assert done.returncode == 2, done.stderr[-2000:]
    assert len(done.stderr.strip().splitlines()) == 1 and "CUDA" in done.stderr
    assert not out.exists()


def test_the_jax_backend_stays_the_default():
    env = envs.make("fetch_reach")
    assert env.config.physics == "mjx" and not env.warp
    assert env.mjx_model.impl.value == "jax"


MODEL = """
<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 .1"/>
    <geom name="post" type="box" size=".1 .1 .1" pos="3 0 .1"/>
    <body name="ball" pos="0 0 1"><freejoint/><geom name="ball" type="sphere" size=".1"/>
      <body name="child" pos="0 0 .3"><joint type="hinge"/><geom name="child" type="capsule" size=".05 .1"/></body>
    </body>
    <body name="crate" pos="1 0 1"><freejoint/><geom name="crate" type="box" size=".1 .1 .1"/></body>
    <body name="ghost" pos="2 0 1"><freejoint/><geom name="ghost" type="box" size=".1 .1 .1" contype="2" conaffinity="2"/></body>
    <body name="hidden" pos="-1 0 1"><freejoint/><geom name="hidden" type="ellipsoid" size=".1 .1 .2"/></body>
  </worldbody>
  <contact><exclude body1="crate" body2="hidden"/></contact>
</mujoco>
"""


def test_the_collision_filter_is_mujocos_on_a_model_of_every_rule():
    """By hand, from the documentation's filter: the two static geoms never meet each other; the
    ball and its child are parent and child; the ghost collides with nothing (its bits meet no
    other geom's); the crate and the hidden ellipsoid are excluded.  Each pair is counted at its
    function's most contacts, an ellipsoid with anything at mjMAXCONPAIR."""
    m = mujoco.MjModel.from_xml_string(MODEL)
    name = lambda g: m.geom(g).name  # noqa: E731
    found = {frozenset((name(a), name(b))) for a, b in mjx_backend.candidate_pairs(m)}
    dynamic = ("ball", "child", "crate", "hidden")
    expected = {frozenset((s, d)) for s in ("floor", "post") for d in dynamic}
    expected |= {frozenset(p) for p in (("ball", "crate"), ("ball", "hidden"), ("child", "crate"), ("child", "hidden"))}
    assert found == expected
    big = mujoco.mjMAXCONPAIR
    counts = {"floor": {"ball": 1, "child": 2, "crate": 4, "hidden": 1}, "post": {"ball": 1, "child": 2, "crate": 8}}
    expected_contacts = sum(c for row in counts.values() for c in row.values()) + big  # post-hidden
    expected_contacts += 1 + big + 2 + big  # ball-crate, ball-hidden, child-crate, child-hidden
    assert mjx_backend.contacts_per_world(m) == expected_contacts
    # condim 3 in a pyramidal cone: 4 rows a contact; no equality, limit or friction loss rows
    assert mjx_backend.constraints_per_world(m) == 4 * expected_contacts


@pytest.mark.parametrize("name", ["fetch_push", "fetch_pick_and_place"])
def test_the_buffers_hold_every_contact_and_row_mujoco_makes_on_fetch(name):
    """MuJoCo's C engine on the env's own model, the gripper driven into the block and the table at
    random for 5 episodes: every contact is of a candidate pair and within its count, and no step
    has more contacts or constraint rows than the buffers are sized for."""
    env = envs.make(name)
    m = env.mj_model
    pairs = set(mjx_backend.candidate_pairs(m))
    per_world, rows = mjx_backend.contacts_per_world(m), mjx_backend.constraints_per_world(m)
    rng = np.random.default_rng(0)
    most_contacts = most_rows = 0
    for _ in range(5):
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = env.settled.qpos, env.settled.qvel
        mujoco.mj_forward(m, d)
        for _ in range(env.max_steps):
            action = rng.uniform(-1, 1, 4)
            action[2] = -abs(action[2])  # down, into the block and the table
            d.mocap_pos[0] = d.xpos[env._gripper_body] + 0.05 * action[:3]
            for _ in range(env.config.n_substeps):
                mujoco.mj_step(m, d)
                seen = {}
                for c in d.contact[: d.ncon]:
                    pair = tuple(sorted((int(c.geom1), int(c.geom2))))
                    assert pair in pairs, (m.geom(pair[0]).name, m.geom(pair[1]).name)
                    seen[pair] = seen.get(pair, 0) + 1
                assert all(k <= mjx_backend.pair_contacts(m, *p) for p, k in seen.items())
                most_contacts, most_rows = max(most_contacts, d.ncon), max(most_rows, d.nefc)
    assert 0 < most_contacts <= per_world and 0 < most_rows <= rows


def test_overflow_bits_are_named():
    assert mjx_backend.overflow_names(1 | 8) == ["nefc (njmax)", "narrowphase (naconmax)"]
    assert mjx_backend.overflow_names(1 << 10) == []  # a capped line search is not an overflow
    assert not mjx_backend.FATAL_OVERFLOW & ((1 << 9) | (1 << 10))


OVERFLOWING_ENV = textwrap.dedent(
    """
    import jax.numpy as jnp
    from aac_jax import envs
    from aac_jax.envs.mass_spring_damper import MassSpringDamper, MassSpringDamperConfig

    class OverflowingSpring(MassSpringDamper):
        '''The mass-spring-damper whose (pretend) contact pool runs out once the mass leaves 0.'''

        name = "overflowing_spring"

        def physics_overflow(self, data):
            return jnp.where(jnp.abs(data.qpos[0]) > 0.0, 8, 0).astype(jnp.int32)

    envs.register("overflowing_spring", OverflowingSpring, MassSpringDamperConfig, replace=True)
    """
)


def test_an_overflow_makes_the_steps_reward_nan(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "overflowing_plugin.py").write_text(OVERFLOWING_ENV)
    import importlib

    importlib.import_module("overflowing_plugin")
    env = envs.make("overflowing_spring")
    import jax

    state = env.reset(jax.random.PRNGKey(0))
    stepped = env.step(state, jnp.ones((env.action_size,)))
    assert int(env.physics_overflow(stepped.data)) == 8 and np.isnan(float(stepped.reward))
    plain = envs.make("mass_spring_damper").step(state, jnp.ones((env.action_size,)))
    assert np.isfinite(float(plain.reward))


def test_a_training_run_whose_physics_overflows_stops_with_the_buffer_named(tmp_path, cli_in_process):
    plugin = tmp_path / "overflowing_plugin.py"
    plugin.write_text(OVERFLOWING_ENV)
    out = tmp_path / "run"
    done = cli_in_process("train", "--plugin", str(plugin), *TINY_CLI, "--env", "overflowing_spring", "--out", str(out))
    assert done.returncode == 2, done.stderr[-2000:]
    (line,) = [x for x in done.stderr.strip().splitlines() if x.startswith("aac-jax")]
    assert "ran out of its narrowphase (naconmax) buffer in the chunk ending at step" in line
    assert "so it is stopped" in line and not out.exists()
