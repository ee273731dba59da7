"""Gymnasium-Robotics' Fetch tasks as the independent reference of the MJX Fetch envs.

:func:`paired_episodes` starts our env from Gymnasium-Robotics' own reset (its joint
positions and velocities copied by joint name, its goal), applies the same actions to both
(a fixed random sequence, or a scripted policy that each env answers from its own
observation), and returns per-step achieved goals and per-episode outcomes of both.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from aac_jax.envs import fetch, robotics
from aac_jax.envs._mjx import load as load_mjx

mjx = load_mjx()  # a test helper: the fetch tests need MJX anyway


class Paired(NamedTuple):
    ours: np.ndarray
    """Achieved goal per step, (episodes, steps, 3)."""
    theirs: np.ndarray
    ours_success: np.ndarray
    """Success at the last step, per episode."""
    theirs_success: np.ndarray
    ours_return: np.ndarray
    theirs_return: np.ndarray


def _joint_width(model, jid):
    return (7, 6) if model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_FREE else (1, 1)


def copied_state(env, gym_env):
    """(qpos, qvel) of ``env``'s model holding gym_env's joint state, joint by joint (our model has no base slides)."""
    m, gm, gd = env.mj_model, gym_env.model, gym_env.data
    qpos, qvel = np.zeros(m.nq), np.zeros(m.nv)
    for j in range(m.njnt):
        g = gm.joint(m.joint(j).name).id
        nq, nv = _joint_width(m, j)
        qpos[m.jnt_qposadr[j] : m.jnt_qposadr[j] + nq] = gd.qpos[gm.jnt_qposadr[g] : gm.jnt_qposadr[g] + nq]
        qvel[m.jnt_dofadr[j] : m.jnt_dofadr[j] + nv] = gd.qvel[gm.jnt_dofadr[g] : gm.jnt_dofadr[g] + nv]
    return qpos, qvel


def scripted_action(observation, goal, task: str) -> np.ndarray:
    """A hand-written controller on the observation layout both envs share.

    push: go to 6 cm behind the block (away from the goal) at block height, then drive through
    it toward the goal; pick_and_place: above the block with the fingers open, down, close,
    then carry it to the goal.
    """
    grip, block = observation[0:3], observation[3:6]
    action = np.zeros(4, np.float32)
    if task == "push":
        direction = goal[:2] - block[:2]
        direction = direction / max(np.linalg.norm(direction), 1e-6)
        behind = np.array([*(block[:2] - 0.06 * direction), block[2]])
        if np.linalg.norm(grip[:2] - behind[:2]) > 0.02:
            lift = np.array([*behind[:2], block[2] + 0.05])
            target = lift if np.linalg.norm(grip[:2] - behind[:2]) > 0.04 else behind
        else:
            target = np.array([*goal[:2], block[2]]) - 0.02 * np.array([*direction, 0.0])
        action[:3] = np.clip(10.0 * (target - grip), -1, 1)
        return action
    fingers = observation[9:11].sum()
    above = block + np.array([0.0, 0.0, 0.05])
    if np.linalg.norm(grip[:2] - block[:2]) > 0.01 and fingers < 0.09 and np.linalg.norm(grip - block) > 0.02:
        action[:3], action[3] = np.clip(10.0 * (above - grip), -1, 1), 1.0
    elif np.linalg.norm(grip - block) > 0.01 and fingers > 0.06:
        action[:3], action[3] = np.clip(10.0 * (block - grip), -1, 1), 1.0
    elif fingers > 0.052:
        action[3] = -1.0
    else:
        action[:3], action[3] = np.clip(10.0 * (goal - grip), -1, 1), -1.0
    return action


def paired_episodes(name: str, episodes: int, policy: str, seed: int = 0, **overrides) -> Paired:
    """``episodes`` paired episodes of env ``name`` under ``policy`` ("random" or "scripted");
    ``overrides``: env settings (e.g. ``physics="mjx-warp"``)."""
    import aac_jax.envs as envs

    env = envs.make(name, **overrides)
    gym_env = robotics.make(fetch.GYMNASIUM_IDS[name]).unwrapped
    start = jax.jit(env.start_from_state)
    step = jax.jit(env.step)
    ours, theirs, ours_ok, theirs_ok, ours_ret, theirs_ret = [], [], [], [], [], []
    for episode in range(episodes):
        obs, _ = gym_env.reset(seed=seed + episode)
        state = start(*copied_state(env, gym_env), obs["desired_goal"])
        rng = np.random.default_rng(seed + episode)
        a_ours, a_theirs, r_ours, r_theirs, info = [], [], 0.0, 0.0, {}
        for _ in range(env.max_steps):
            if policy == "random":
                act_ours = act_theirs = rng.uniform(-1, 1, 4).astype(np.float32)
            else:
                act_ours = scripted_action(
                    np.asarray(state.obs.observation), np.asarray(state.obs.desired_goal), env.task
                )
                act_theirs = scripted_action(obs["observation"], obs["desired_goal"], env.task)
            state = step(state, jnp.asarray(act_ours))
            obs, reward, _, _, info = gym_env.step(act_theirs)
            a_ours.append(np.asarray(state.obs.achieved_goal))
            a_theirs.append(obs["achieved_goal"].copy())
            r_ours, r_theirs = r_ours + float(state.reward), r_theirs + float(reward)
        ours.append(a_ours), theirs.append(a_theirs)
        ours_ok.append(bool(state.success)), theirs_ok.append(bool(info["is_success"]))
        ours_ret.append(r_ours), theirs_ret.append(r_theirs)
    return Paired(*(np.asarray(x) for x in (ours, theirs, ours_ok, theirs_ok, ours_ret, theirs_ret)))


def paired_batch(name: str, episodes: int, policy: str, seed: int = 0, **overrides) -> Paired:
    """:func:`paired_episodes` with our side batched: every episode's Gymnasium-Robotics run first
    (sequential, its actions kept), then all of ours at once under ``jax.vmap`` from the starts it
    recorded (the same actions for "random"; for "scripted", each env answers its own observation);
    ``overrides``: env settings (e.g. Gymnasium-Robotics' solver, ``solver_iterations=100``)."""
    import aac_jax.envs as envs

    env = envs.make(name, **overrides)
    gym_env = robotics.make(fetch.GYMNASIUM_IDS[name]).unwrapped
    start = jax.jit(env.start_from_state)
    starts, actions, theirs, theirs_ok, theirs_ret = [], [], [], [], []
    for episode in range(episodes):
        obs, _ = gym_env.reset(seed=seed + episode)
        starts.append(start(*copied_state(env, gym_env), obs["desired_goal"]))
        rng = np.random.default_rng(seed + episode)
        acts, achieved, total, info = [], [], 0.0, {}
        for _ in range(env.max_steps):
            if policy == "random":
                act = rng.uniform(-1, 1, 4).astype(np.float32)
            else:
                act = scripted_action(obs["observation"], obs["desired_goal"], env.task)
            obs, reward, _, _, info = gym_env.step(act)
            acts.append(act), achieved.append(obs["achieved_goal"].copy())
            total += float(reward)
        actions.append(acts), theirs.append(achieved)
        theirs_ok.append(bool(info["is_success"])), theirs_ret.append(total)
    state = jax.tree.map(lambda *xs: jnp.stack(xs), *starts)
    step = jax.jit(jax.vmap(env.step))
    actions = np.asarray(actions, np.float32)
    ours, total = [], np.zeros(episodes)
    for t in range(env.max_steps):
        if policy == "random":
            act = actions[:, t]
        else:
            obs, goal = np.asarray(state.obs.observation), np.asarray(state.obs.desired_goal)
            act = np.stack([scripted_action(obs[i], goal[i], env.task) for i in range(episodes)])
        state = step(state, jnp.asarray(act))
        ours.append(np.asarray(state.obs.achieved_goal))
        total += np.asarray(state.reward, np.float64)
    ours = np.stack(ours, axis=1)
    return Paired(ours, np.asarray(theirs), np.asarray(state.success, bool), np.asarray(theirs_ok), total,
                  np.asarray(theirs_ret))  # fmt: skip
