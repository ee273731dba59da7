"""Advisers in front of an outside policy on a Gymnasium goal env: evaluation over many episodes
on a vector env (one worker process per core), and gain tuning with held-out validation.

A policy is anything that maps a batch of goal-env observation dicts to actions
(:mod:`aac_jax.run.policies` loads the authors' ``.pt`` actors, Stable-Baselines3 zips and our
own runs).  The env is one of ours (``mass_spring_damper``, ...), a Gymnasium-Robotics task
(``FetchReach-v4``, ``HandManipulateBlockRotateXYZ-v1``, ...) or any registered Gymnasium goal
env.  Each worker holds ``Advised(GoalDistance(env))``: the adviser is reset with every episode,
and the distance is measured to the real goal, never the shown one.

The policy runs in this process on the whole batch; the workers step the envs.  An episode is
``steps`` steps from ``reset(seed=s)``; one that terminates earlier keeps its values at the
step it ended.  Per episode: the final distance, the steady-state error (the mean distance over
the last ``window`` steps) and success at the last step.
"""

from __future__ import annotations

import functools
import os
from typing import Callable, NamedTuple, Optional, Sequence

import numpy as np

from aac_jax.advising.gains import format_spec, label_of, parse_spec
from aac_jax.errors import BadInput

NO_ADVISER = parse_spec("1,0,0")
"""The identity adviser: the policy sees the real goal (every kind's baseline)."""
AUTHORS_KI = (0.3, 0.5, 1.0)
AUTHORS_SIGMA = (0.1, 0.2, 0.3)
ROBOTICS_PREFIXES = ("Fetch", "HandManipulate", "HandReach")


class Episode(NamedTuple):
    """One episode of one adviser."""

    adviser: str
    """The adviser's spec (``aac_jax.advising.gains.format_spec``)."""
    seed: int
    """The episode's reset seed."""
    final_distance: float
    """The task's distance to the real goal at the last step."""
    steady_state_error: float
    """The mean of that distance over the last ``window`` steps."""
    success: bool
    """The env's ``is_success`` at the last step."""
    steps: int
    """Steps run (fewer than asked when the env terminated)."""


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


def make_env(env_id: str, steps: int):
    """``Advised(GoalDistance(env))`` with the identity adviser, truncated at ``steps``."""
    import gymnasium

    from aac_jax import envs as envs_lib
    from aac_jax.envs import gymnasium as gym_lib
    from aac_jax.envs import robotics

    if env_id in envs_lib.names():
        env = gymnasium.wrappers.TimeLimit(gym_lib.make(env_id), steps)
    elif env_id.startswith(ROBOTICS_PREFIXES):
        env = robotics.make(env_id, max_episode_steps=steps)
    else:
        try:
            env = gymnasium.make(env_id, max_episode_steps=steps)
        except gymnasium.error.Error as err:
            raise BadInput(f"no Gymnasium env {env_id!r} ({err}); ours are {', '.join(envs_lib.names())}") from None
    return gym_lib.Advised(_goal_distance_wrapper()(env), NO_ADVISER)


def _worker_env(env_id: str, steps: int):
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()  # the worker's adviser runs on JAX's CPU backend, one thread of it
    return make_env(env_id, steps)


def vector_env(env_id: str, steps: int, jobs: int):
    """``jobs`` envs stepped together: in one worker process each (spawned, so the JAX state of
    this process is not forked), or in this process for ``jobs == 1``."""
    import gymnasium

    make = functools.partial(_worker_env, env_id, steps)
    if jobs == 1:
        return gymnasium.vector.SyncVectorEnv([functools.partial(make_env, env_id, steps)])
    return gymnasium.vector.AsyncVectorEnv([make] * jobs, context="spawn")


def check_env(env_id: str, steps: int, advisers: Sequence) -> dict:
    """Build the env here once, so a bad id, a policy-free mistake or an adviser that does not fit
    the goal fails with one line before any worker starts; returns its spaces."""
    env = make_env(env_id, steps)
    try:
        for adviser in advisers:
            env.set_adviser(adviser)
        space = env.observation_space
        return {"goal_size": int(space["desired_goal"].shape[0]), "action": env.action_space}
    finally:
        env.close()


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
) -> list[Episode]:
    """Every adviser on every seed's episode; see the module docstring.  ``vec`` reuses an
    open :func:`vector_env` (its size sets the batch)."""
    if not 1 <= window <= steps:
        raise BadInput(f"the window must be in [1, steps = {steps}], got {window}")
    if not seeds:
        raise BadInput("no episodes to run")
    own = vec is None
    if own:
        check_env(env_id, steps, advisers)
        vec = vector_env(env_id, steps, max(1, min(jobs, len(seeds))))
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
                success, length, done = np.zeros(n, bool), np.zeros(n, int), np.zeros(n, bool)
                for t in range(steps):
                    obs, _, terminated, _, info = vec.step(np.asarray(policy(obs), np.float32))
                    live = ~done
                    distance[t, live] = np.asarray(info["goal_distance"])[live]
                    success[live] = np.asarray(info["is_success"], bool)[live]
                    length[live] += 1
                    done |= np.asarray(terminated, bool)
                    if done.all():
                        break
                for i, seed in enumerate(batch):
                    run = distance[: length[i], i]
                    rows.append(
                        Episode(
                            label,
                            int(seed),
                            float(run[-1]),
                            float(np.mean(run[-window:])),
                            bool(success[i]),
                            int(length[i]),
                        )
                    )
                bar.update(len(batch))
    finally:
        bar.close()
        if own:
            vec.close()
    return rows


class Summary(NamedTuple):
    """One adviser's episodes, summarised with 95 % intervals (``stats.Interval`` dicts)."""

    adviser: str
    episodes: int
    final_distance: dict
    steady_state_error: dict
    success: dict
    final_reduction: Optional[dict]
    """1 - mean(adviser) / mean(baseline) of the final distance, paired by episode; None for the baseline."""
    steady_state_reduction: Optional[dict]


def summarise(rows: Sequence[Episode], baseline: str) -> list[Summary]:
    """Per adviser (in the order first met): bootstrap intervals over episodes, Wilson intervals of
    success, and the reductions against ``baseline`` paired on the episodes both ran."""
    from aac_jax.run import stats

    order = list(dict.fromkeys(r.adviser for r in rows))
    per = {a: {r.seed: r for r in rows if r.adviser == a} for a in order}
    if baseline not in per:
        raise BadInput(f"the baseline {baseline!r} has no episodes")
    out = []
    for a in order:
        seeds = sorted(per[a])
        final = np.array([per[a][s].final_distance for s in seeds])
        steady = np.array([per[a][s].steady_state_error for s in seeds])
        wins = sum(per[a][s].success for s in seeds)
        reductions = (None, None)
        if a != baseline:
            shared = [s for s in seeds if s in per[baseline]]
            if len(shared) != len(seeds):
                raise BadInput(f"{a} ran episodes the baseline did not; the reductions are paired by episode")
            base_final = np.array([per[baseline][s].final_distance for s in shared])
            base_steady = np.array([per[baseline][s].steady_state_error for s in shared])
            reductions = (
                stats.bootstrap(stats.reduction, base_final, final).as_dict(),
                stats.bootstrap(stats.reduction, base_steady, steady).as_dict(),
            )
        out.append(
            Summary(
                a,
                len(seeds),
                stats.bootstrap(stats.mean, final).as_dict(),
                stats.bootstrap(stats.mean, steady).as_dict(),
                stats.wilson(wins, len(seeds)).as_dict(),
                *reductions,
            )
        )
    return out


class Tuned(NamedTuple):
    """The result of :func:`tune`."""

    chosen: str
    """The candidate with the lowest mean steady-state error on the tuning episodes."""
    tuning: list
    """Every candidate and the baseline on the tuning episodes (Episode rows)."""
    validation: list
    """The baseline, the chosen adviser and any references on the validation episodes."""


def tune(
    env_id: str,
    policy: Callable,
    candidates: Sequence,
    tune_seeds: Sequence[int],
    validation_seeds: Sequence[int],
    steps: int,
    window: int,
    jobs: int = 1,
    references: Sequence = (),
    progress: bool = True,
) -> Tuned:
    """Choose among ``candidates`` on the tuning episodes by mean steady-state error, then run the
    baseline (no adviser), the chosen one and ``references`` on the validation episodes, which
    share no seed with the tuning ones.  One set of workers serves both."""
    shared = sorted(set(tune_seeds) & set(validation_seeds))
    if shared:
        raise BadInput(f"the tuning and validation episodes share seeds {shared[:5]}; held-out means disjoint")
    if not candidates:
        raise BadInput("no candidate advisers to tune")
    check_env(env_id, steps, [*candidates, *references])
    vec = vector_env(env_id, steps, max(1, min(jobs, max(len(tune_seeds), len(validation_seeds)))))
    try:
        tuning = evaluate(
            env_id, policy, [NO_ADVISER, *candidates], tune_seeds, steps, window, progress=progress, vec=vec
        )
        means = {}
        for row in tuning:
            means.setdefault(row.adviser, []).append(row.steady_state_error)
        labels = [format_spec(c) for c in candidates]
        chosen = min(labels, key=lambda a: float(np.mean(means[a])))
        picked = candidates[labels.index(chosen)]
        others = [r for r in references if format_spec(r) not in (chosen, format_spec(NO_ADVISER))]
        validation = evaluate(
            env_id, policy, [NO_ADVISER, picked, *others], validation_seeds, steps, window, progress=progress, vec=vec
        )
    finally:
        vec.close()
    return Tuned(chosen, tuning, validation)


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
    try:
        spec = gymnasium.spec(env_id)
    except gymnasium.error.Error as err:
        raise BadInput(f"no Gymnasium env {env_id!r} ({err})") from None
    if spec.max_episode_steps is None:
        raise BadInput(f"{env_id} has no episode length of its own: give --steps")
    return int(spec.max_episode_steps)


def cpu_jobs() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _ci(i: dict, digits: int = 4) -> str:
    return f"{i['point']:.{digits}g} [{i['low']:.{digits}g}, {i['high']:.{digits}g}]"


def _pct(i: Optional[dict]) -> str:
    return "baseline" if i is None else f"{i['point']:+.0%} [{i['low']:+.0%}, {i['high']:+.0%}]"


def format_summaries(summaries: Sequence[Summary], highlight: str = "") -> str:
    """A Markdown table of :func:`summarise`'s rows; ``highlight`` is marked with a star."""
    lines = [
        "| adviser | episodes | final distance [95 % CI] | reduction | steady-state error [95 % CI] | reduction | success [95 % CI] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        star = " *" if s.adviser == highlight else ""
        lines.append(
            f"| {label_of(s.adviser)}{star} | {s.episodes} | {_ci(s.final_distance)} | {_pct(s.final_reduction)} | "
            f"{_ci(s.steady_state_error)} | {_pct(s.steady_state_reduction)} | {_ci(s.success, 2)} |"
        )
    return "\n".join(lines)
