"""Advisers in front of an outside policy on a Gymnasium goal env: evaluation over many episodes
on a vector env (one worker process per core), and gain tuning with held-out validation.

A policy is anything that maps a batch of goal-env observation dicts to actions
(:mod:`aac_jax.outside.policies` loads the authors' ``.pt`` actors, Stable-Baselines3 zips and our
own runs).  The env is one of ours (``mass_spring_damper``, ...), a Gymnasium-Robotics task
(``FetchReach-v4``, ``HandManipulateBlockRotateXYZ-v1``, ...) or any registered Gymnasium goal
env.  Each worker holds ``Advised(GoalDistance(env))``: the adviser is reset with every episode,
and the distance is measured to the real goal, never the shown one.

The policy runs in this process, on one observation at a time in the workers' fixed order, so an
episode's numbers do not depend on how many workers there are (a policy on a batch of two can
differ in the last bits from the same policy on one, and the closed loop amplifies that); the
workers step the envs.

An episode is ``steps`` steps from ``reset(seed=s)``.  A steady state means holding the goal, so
by default an env's ``terminated`` (an env that ends an episode on success, say) does not end
it: the goal env's reward and success are functions of its state, so stepping on is well
defined, and the step it first said ``terminated`` is recorded (``terminated_at``).  With
``stop_at_terminated`` an episode ends there instead and keeps its values at the step it ended.
Per episode: the final distance, the steady-state error (the mean distance over the last
``window`` steps of those run) and success at the last step.
"""

from __future__ import annotations

import functools
import os
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from aac_jax.advising.specs import format_spec, parse_spec
from aac_jax.errors import BadInput

NO_ADVISER = parse_spec("1,0,0")
"""The identity adviser: the policy sees the real goal (every kind's baseline)."""
AUTHORS_KI = (0.3, 0.5, 1.0)
AUTHORS_SIGMA = (0.1, 0.2, 0.3)
ROBOTICS_PREFIXES = ("Fetch", "HandManipulate", "HandReach")


class Episode(NamedTuple):
    """One episode of one adviser."""

    adviser: str
    """The adviser's spec (``aac_jax.advising.specs.format_spec``)."""
    seed: int
    """The episode's reset seed."""
    final_distance: float
    """The task's distance to the real goal at the last step."""
    steady_state_error: float
    """The mean of that distance over the last ``window`` steps."""
    success: bool
    """The env's ``is_success`` at the last step."""
    steps: int
    """Steps run: the steps asked, unless the episode stopped at ``terminated`` (or the env's own time limit)."""
    terminated_at: Optional[int] = None
    """The first step (1-based) at which the env said ``terminated``; None if it never did."""
    policy: str = ""
    """Which policy acted (its source, as given), when several were evaluated."""


def authors_grid(env_id: str) -> list:
    """The authors' 2025 sweep for a Fetch or Hand task: kp = 1, ki x sigma, on the position
    goal (Fetch, ``antiwindup``) or on the rotation of a 7-D pose goal (Hand, ``pose``)."""
    if env_id.startswith("Fetch"):
        return [parse_spec(f"antiwindup:1,{ki:g},{s:g}") for ki in AUTHORS_KI for s in AUTHORS_SIGMA]
    if env_id.startswith("HandManipulate"):
        return [parse_spec(f"pose:1,0,0.1/1,{ki:g},{s:g}") for ki in AUTHORS_KI for s in AUTHORS_SIGMA]
    raise BadInput(f"no default advisers for {env_id!r}: give them (e.g. --adviser antiwindup:1,0.3,0.1)")


def task_distance(env, achieved, desired) -> float:
    """The task's own distance: a Hand rotation task's angle (rad), another Hand task's position
    distance, and otherwise the Euclidean distance of the goal vectors."""
    base = env.unwrapped
    if hasattr(base, "_goal_distance"):
        d_pos, d_rot = base._goal_distance(np.asarray(achieved), np.asarray(desired))
        return float(d_rot if "Rotate" in str(getattr(base.spec, "id", "")) else d_pos)
    return float(np.linalg.norm(np.asarray(achieved, np.float64) - np.asarray(desired, np.float64)))


def _goal_distance_wrapper():
    import gymnasium

    class GoalDistance(gymnasium.Wrapper):
        """Adds ``info["goal_distance"]``, the task's distance from the achieved to the env's own goal."""

        def _measure(self, obs, info):
            return dict(info, goal_distance=task_distance(self.env, obs["achieved_goal"], obs["desired_goal"]))

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            return obs, self._measure(obs, info)

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs, reward, terminated, truncated, self._measure(obs, info)

    return GoalDistance


def _hold_past_termination_wrapper():
    import gymnasium

    class HoldPastTermination(gymnasium.Wrapper):
        """Steps on past the env's ``terminated``: reports ``terminated=False`` and the env's own
        flag as ``info["env_terminated"]``, so a vector env does not reset the episode."""

        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            return obs, reward, False, truncated, dict(info, env_terminated=bool(terminated))

    return HoldPastTermination


def import_modules(imports: Sequence[str]) -> None:
    """Import each ``MODULE`` (or ``path/file.py``) that registers Gymnasium envs, as ``--import``
    asks; the working directory is searched first, as ``python -m`` would.  BadInput names a
    module that cannot be imported, and what it raised."""
    import sys

    from aac_jax import plugins

    for name in imports:
        if name.endswith(".py"):
            if not os.path.isfile(name):
                raise BadInput(f"--import {name}: no such file")
            # under its own name: a Gymnasium registration in it names its entry point "file:Class"
            plugins.import_module(name, f"--import {name}", as_name=os.path.splitext(os.path.basename(name))[0])
        else:
            if os.getcwd() not in sys.path:
                sys.path.insert(0, os.getcwd())
            plugins.import_module(name, f"--import {name}")


def _gymnasium_id(env_id: str) -> str:
    """The registered id of ``MODULE:ID`` (Gymnasium's own form), its module imported first; other ids unchanged."""
    module, sep, rest = env_id.partition(":")
    if not sep:
        return env_id
    try:
        import_modules([module])
    except BadInput as err:
        raise BadInput(f"--env {env_id!r}: {str(err).split(': ', 1)[1]}") from None
    return rest


def _not_found(env_id: str, err) -> BadInput:
    from aac_jax import envs as envs_lib

    return BadInput(
        f"no Gymnasium env {env_id!r} ({err}); if a package registers it, import it first with --import PACKAGE, "
        f"or name it as PACKAGE:{env_id.split(':')[-1]}; ours are {', '.join(envs_lib.names())}"
    )


def check_env_id(env_id: str) -> None:
    """Refuse, cheaply and first, an env id that names nothing (the env is not built)."""
    import gymnasium

    from aac_jax import envs as envs_lib

    if env_id in envs_lib.names() or env_id.startswith(ROBOTICS_PREFIXES):
        return
    registered = _gymnasium_id(env_id)
    try:
        gymnasium.spec(registered)
    except gymnasium.error.Error as err:
        raise _not_found(env_id, err) from None


def make_env(env_id: str, steps: int, stop_at_terminated: bool = False):
    """``Advised(GoalDistance(env))`` with the identity adviser, truncated at ``steps``; unless
    ``stop_at_terminated``, the env's ``terminated`` is held back (``HoldPastTermination``).
    ``env_id`` is one of ours, a Gymnasium-Robotics task, or any registered id (``MODULE:ID``
    imports MODULE first)."""
    import gymnasium

    from aac_jax import envs as envs_lib
    from aac_jax.envs import gymnasium as gym_lib
    from aac_jax.envs import robotics

    if env_id in envs_lib.names():
        env = gymnasium.wrappers.TimeLimit(gym_lib.make(env_id), steps)
    elif env_id.startswith(ROBOTICS_PREFIXES):
        env = robotics.make(env_id, max_episode_steps=steps)
    else:
        registered = _gymnasium_id(env_id)
        try:
            env = gymnasium.make(registered, max_episode_steps=steps)
        except gymnasium.error.Error as err:
            raise _not_found(env_id, err) from None
    if not stop_at_terminated:
        env = _hold_past_termination_wrapper()(env)
    return gym_lib.Advised(_goal_distance_wrapper()(env), NO_ADVISER)


def _worker_env(env_id: str, steps: int, stop_at_terminated: bool, imports: tuple, plugin_modules: tuple, cwd: str):
    """A worker process's env: the worker is an entry point of its own (spawned by
    :func:`vector_env`), so it sets up its CPU backend and loads this process's plug-ins first."""
    from aac_jax import plugins
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()  # the worker's adviser runs on JAX's CPU backend, one thread of it
    os.chdir(cwd)
    plugins.load(plugin_modules)  # a spawned worker starts with none of this process's registrations
    import_modules(imports)
    return make_env(env_id, steps, stop_at_terminated)


def vector_env(env_id: str, steps: int, jobs: int, stop_at_terminated: bool = False, imports: Sequence[str] = ()):
    """``jobs`` envs stepped together: in one worker process each (spawned, so the JAX state of
    this process is not forked, each importing ``imports`` first), or in this process for ``jobs == 1``."""
    import gymnasium

    if jobs == 1:
        return gymnasium.vector.SyncVectorEnv([functools.partial(make_env, env_id, steps, stop_at_terminated)])
    from aac_jax import plugins

    loaded = plugins.loaded()
    make = functools.partial(_worker_env, env_id, steps, stop_at_terminated, tuple(imports), loaded, os.getcwd())
    return gymnasium.vector.AsyncVectorEnv([make] * jobs, context="spawn")


def act_one_at_a_time(policy: Callable, obs: dict, live: Sequence[bool]) -> np.ndarray:
    """The policy's action for each live env's observation, one observation per call, in the
    envs' order (the others get zeros: their steps are not counted)."""
    n = len(live)
    actions = None
    for i in range(n):
        if not live[i]:
            continue
        action = np.asarray(policy({k: np.asarray(v[i]) for k, v in obs.items()}), np.float32)
        if actions is None:
            actions = np.zeros((n, *action.shape), np.float32)
        actions[i] = action
    return actions


def check_env(env_id: str, steps: int, advisers: Sequence, policy: Optional[Callable] = None) -> dict:
    """Build the env here once, so a bad id, an adviser that does not fit the goal, or a policy made
    for another env fails with one line before any worker starts; returns its spaces."""
    env = make_env(env_id, steps)
    try:
        for adviser in advisers:
            env.set_adviser(adviser)
        space = env.observation_space
        if policy is not None:
            check_policy(policy, env, env_id)
        return {"goal_size": int(space["desired_goal"].shape[0]), "action": env.action_space}
    finally:
        env.close()


def check_policy(policy: Callable, env, env_id: str) -> None:
    """The policy acts on one of the env's observations and returns an action of the env's shape,
    or BadInput says in one line what does not fit (its own error, or the two shapes)."""
    from aac_jax.errors import first_line

    obs, _ = env.reset(seed=0)
    declared = getattr(policy, "observation_sizes", lambda: None)()
    if declared is not None:
        have = {k: int(np.prod(space.shape)) for k, space in env.observation_space.spaces.items()}
        wrong = {k: (n, have.get(k)) for k, n in declared.items() if have.get(k) != n}
        if wrong:
            parts = ", ".join(f"{k} {n} (the env's: {m})" for k, (n, m) in wrong.items())
            raise BadInput(f"the policy does not fit {env_id}: it takes {parts}")
    try:
        action = np.asarray(policy({k: np.asarray(v) for k, v in obs.items()}), np.float32)
    except Exception as err:  # the policy's own library raises its own kinds for a wrong input
        raise BadInput(
            f"the policy does not fit {env_id}: acting on its observation failed ({type(err).__name__}: "
            f"{first_line(err)})"
        ) from None
    want = tuple(env.action_space.shape)
    if action.shape != want:
        raise BadInput(
            f"the policy does not fit {env_id}: it returns actions of shape {action.shape}, the env takes {want}"
        )


def evaluate(
    env_id: str,
    policy: Callable,
    advisers: Sequence,
    seeds: Sequence[int],
    steps: int,
    window: int,
    jobs: int = 1,
    progress: bool = True,
    vec=None,
    stop_at_terminated: bool = False,
    imports: Sequence[str] = (),
    traces: Optional[list] = None,
) -> list[Episode]:
    """Every adviser on every seed's episode; see the module docstring.  ``vec`` reuses an
    open :func:`vector_env` (its size sets how many episodes run side by side).  ``traces``, a
    list, receives each episode's per-step distance (an array), in the order of the rows."""
    if not 1 <= window <= steps:
        raise BadInput(f"the window must be in [1, steps = {steps}], got {window}")
    if not seeds:
        raise BadInput("no episodes to run")
    own = vec is None
    if own:
        check_env(env_id, steps, advisers, policy)
        vec = vector_env(env_id, steps, max(1, min(jobs, len(seeds))), stop_at_terminated, imports)
    from tqdm import tqdm

    n = vec.num_envs
    bar = tqdm(total=len(advisers) * len(seeds), desc=f"{env_id} episodes", unit="ep", disable=not progress)
    rows = []
    try:
        for adviser in advisers:
            vec.call("set_adviser", adviser)
            label = format_spec(adviser)
            for first in range(0, len(seeds), n):
                batch = list(seeds[first : first + n])
                padded = batch + [batch[-1]] * (n - len(batch))  # spare workers repeat the last seed
                obs, _ = vec.reset(seed=padded)
                distance = np.zeros((steps, n))
                success, length = np.zeros(n, bool), np.zeros(n, int)
                done = np.arange(n) >= len(batch)  # the spare workers' episodes are not run
                first_terminated = np.zeros(n, int)
                for t in range(steps):
                    live = ~done
                    obs, _, terminated, truncated, info = vec.step(act_one_at_a_time(policy, obs, live))
                    distance[t, live] = np.asarray(info["goal_distance"])[live]
                    success[live] = np.asarray(info["is_success"], bool)[live]
                    length[live] += 1
                    said = np.asarray(info.get("env_terminated", terminated), bool) & live & (first_terminated == 0)
                    first_terminated[said] = t + 1
                    done |= np.asarray(terminated, bool) | np.asarray(truncated, bool)
                    if done.all():
                        break
                for i, seed in enumerate(batch):
                    run = distance[: length[i], i]
                    if traces is not None:
                        traces.append(run.astype(np.float32))
                    rows.append(
                        Episode(
                            label,
                            int(seed),
                            float(run[-1]),
                            float(np.mean(run[-window:])),
                            bool(success[i]),
                            int(length[i]),
                            int(first_terminated[i]) or None,
                        )
                    )
                bar.update(len(batch))
    finally:
        bar.close()
        if own:
            vec.close()
    return rows


def default_steps(env_id: str) -> int:
    """The env's own episode length (its TimeLimit), which the policy was presumably trained on."""
    import gymnasium

    from aac_jax import envs as envs_lib

    if env_id in envs_lib.names():
        return int(envs_lib.make(env_id).max_steps)
    if env_id.startswith(ROBOTICS_PREFIXES):
        from aac_jax.envs import robotics

        env = robotics.make(env_id)
        try:
            return int(env.spec.max_episode_steps)
        finally:
            env.close()
    registered = _gymnasium_id(env_id)  # MODULE:ID: gymnasium.spec does not import MODULE itself
    try:
        spec = gymnasium.spec(registered)
    except gymnasium.error.Error as err:
        raise _not_found(env_id, err) from None
    if spec.max_episode_steps is None:
        raise BadInput(f"{env_id} has no episode length of its own: give --steps")
    return int(spec.max_episode_steps)


def cpu_jobs() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)
