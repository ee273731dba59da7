"""aac_jax.envs.robotics: Gymnasium-Robotics' Fetch and Hand envs under MuJoCo 4 (the joint-type
enum fix), and the authors' committed actors solving them, bare and behind an adviser."""

import os

import mujoco
import numpy as np
import pytest

from aac_jax.advising import specs as gains
from aac_jax.envs import robotics
from aac_jax.envs.gymnasium import Advised
from aac_jax.errors import BadInput
from aac_jax.outside import policies

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JOINTS = """
<mujoco><worldbody>
  <body name="free"><freejoint name="free"/><geom size="0.1"/></body>
  <body name="ball" pos="1 0 0"><joint name="ball" type="ball"/><geom size="0.1"/>
    <body name="hinge" pos="0 1 0"><joint name="hinge" type="hinge"/><geom size="0.1"/>
      <body name="slide" pos="0 0 1"><joint name="slide" type="slide"/><geom size="0.1"/></body>
    </body>
  </body>
</worldbody></mujoco>
"""


def test_the_replacement_joint_helpers_address_each_joint_type_by_its_address():
    model = mujoco.MjModel.from_xml_string(JOINTS)
    data = mujoco.MjData(model)
    sizes = {"free": (7, 6), "ball": (4, 3), "hinge": (1, 1), "slide": (1, 1)}
    for name, (nq, nv) in sizes.items():
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        q, v = np.arange(1, nq + 1) * 0.1, np.arange(1, nv + 1) * -0.2
        robotics._set_qpos(model, data, name, q)
        robotics._set_qvel(model, data, name, v)
        np.testing.assert_array_equal(data.qpos[model.jnt_qposadr[j] : model.jnt_qposadr[j] + nq], q)
        np.testing.assert_array_equal(data.qvel[model.jnt_dofadr[j] : model.jnt_dofadr[j] + nv], v)
        np.testing.assert_array_equal(robotics._get_qpos(model, data, name), q)
        np.testing.assert_array_equal(robotics._get_qvel(model, data, name), v)
    with pytest.raises(ValueError, match="has 7 positions"):
        robotics._set_qpos(model, data, "free", [0.0, 1.0])


def _success(env, policy, episodes, steps):
    wins = []
    for i in range(episodes):
        obs, _ = env.reset(seed=100 + i)  # the authors' reset seeds
        for _ in range(steps):
            obs, _, _, _, info = env.step(policy(obs))
        wins.append(bool(info["is_success"]))
    return np.mean(wins)


def test_fetch_resets_under_mujoco_4_and_the_authors_actor_reaches():
    assert robotics.enum_compare_broken() == (int(mujoco.__version__.split(".")[0]) >= 4)
    policy = policies.load_policy(os.path.join(ROOT, "examples", "authors_policies", "FetchReach_pqe_sd100.pt"))
    env = robotics.make("FetchReach-v4", max_episode_steps=50)
    assert _success(env, policy, 5, 50) >= 0.8  # 10 of 10 measured
    # an identity adviser changes nothing; an anti-windup PI still reaches
    advised = Advised(robotics.make("FetchReach-v4", max_episode_steps=50), gains.parse_spec("antiwindup:1,0,0.2"))
    assert advised.dt == pytest.approx(0.04)
    assert _success(advised, policy, 3, 50) == _success(env, policy, 3, 50)
    assert _success(Advised(env, gains.parse_spec("antiwindup:1,0.5,0.2")), policy, 3, 50) >= 2 / 3


def test_a_hand_rotation_with_the_attitude_adviser_in_front():
    policy = policies.load_policy(
        os.path.join(ROOT, "examples", "authors_policies", "HandManipulateBlockRotateXYZ_pqe_sd100.pt")
    )
    env = robotics.make("HandManipulateBlockRotateXYZ-v1", max_episode_steps=50)
    # the goal is a 7-D pose (position, then a quaternion); an identity pose adviser shows it unchanged
    advised = Advised(env, gains.parse_spec("pose:1,0,0.1/1,0,0.1"))
    obs, _ = advised.reset(seed=100)
    np.testing.assert_allclose(obs["desired_goal"], advised.real_goal, atol=1e-5)
    assert _success(advised, policy, 3, 50) >= 1 / 3  # 7 of 10 bare, measured


def test_an_unknown_env_is_refused_with_examples():
    with pytest.raises(BadInput, match="no Gymnasium-Robotics env 'FetchReach-v2'"):
        robotics.make("FetchReach-v2")


def test_the_authors_v2_ids_are_gone_and_their_v4_successors_are_registered():
    """docs/tutorials/pretrained.md: the authors ran FetchReach-v2 and its kin; the installed
    gymnasium-robotics registers none of those ids, and registers -v4 for each."""
    import gymnasium
    import gymnasium_robotics

    gymnasium.register_envs(gymnasium_robotics)
    for task in ("FetchReach", "FetchPush", "FetchPickAndPlace"):
        assert f"{task}-v4" in gymnasium.registry
        assert f"{task}-v2" not in gymnasium.registry
