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

from aac_jax.advising.specs import format_spec, label_of, parse_spec
from aac_jax.errors import BadInput
from aac_jax.reports import stats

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
    """The same ratio of means of the steady-state error: the figure the ranking and choice use."""
    steady_state_median_reduction: Optional[dict] = None
    """The per-episode picture: the median over episodes of 1 - adviser / baseline on the same episode."""
    diverged: int = 0
    """Episodes whose distance was not finite (they leave the intervals NaN)."""
    terminated: int = 0
    """Episodes in which the env said ``terminated`` at some step."""
    steps_past_termination: int = 0
    """Steps measured after the env first said ``terminated``, summed over the episodes."""
    shortest: int = 0
    """The fewest steps any episode ran (below the steps asked when episodes stopped early)."""


def summarise(rows: Sequence[Episode], baseline: str) -> list[Summary]:
    """Per adviser (in the order first met): bootstrap intervals over episodes, Wilson intervals of
    success, and the reductions against ``baseline`` paired on the episodes both ran."""
    order = list(dict.fromkeys(r.adviser for r in rows))
    per = {a: {r.seed: r for r in rows if r.adviser == a} for a in order}
    if baseline not in per:
        raise BadInput(f"the baseline {baseline!r} has no episodes")
    out = []
    for a in order:
        seeds = sorted(per[a])
        episodes = [per[a][s] for s in seeds]
        final = np.array([e.final_distance for e in episodes])
        steady = np.array([e.steady_state_error for e in episodes])
        wins = sum(e.success for e in episodes)
        reductions = (None, None, None)
        if a != baseline:
            shared = [s for s in seeds if s in per[baseline]]
            if len(shared) != len(seeds):
                raise BadInput(f"{a} ran episodes the baseline did not; the reductions are paired by episode")
            base_final = np.array([per[baseline][s].final_distance for s in shared])
            base_steady = np.array([per[baseline][s].steady_state_error for s in shared])
            reductions = _reductions(base_final, base_steady, final, steady)
        out.append(_summary(a, len(seeds), final, steady, stats.wilson(wins, len(seeds)), reductions, episodes))
    return out


def _reductions(base_final, base_steady, final, steady) -> tuple:
    """Against the baseline, paired: final-distance and steady-state reductions (means), and the
    median steady-state reduction."""
    return (
        stats.bootstrap(stats.reduction, base_final, final).as_dict(),
        stats.bootstrap(stats.reduction, base_steady, steady).as_dict(),
        stats.bootstrap(stats.median_reduction, base_steady, steady).as_dict(),
    )


def _summary(adviser, samples, final, steady, success, reductions, episodes) -> "Summary":
    """One adviser's :class:`Summary` from its samples (episodes or policies) and its episodes."""
    ended = [e for e in episodes if e.terminated_at is not None]
    return Summary(
        adviser,
        samples,
        stats.bootstrap(stats.mean, final).as_dict(),
        stats.bootstrap(stats.mean, steady).as_dict(),
        success.as_dict(),
        *reductions,
        diverged=stats.diverged(final, steady),
        terminated=len(ended),
        steps_past_termination=int(sum(e.steps - e.terminated_at for e in ended)),
        shortest=int(min(e.steps for e in episodes)),
    )


def summarise_over_policies(rows: Sequence[Episode], baseline: str) -> list[Summary]:
    """Per adviser, with each *policy* (a training seed, say) as one sample: its mean over its own
    episodes.  Intervals are over policies, reductions paired by policy; ``episodes`` counts the
    policies, and the success rate is the mean of the policies' rates."""
    policies = list(dict.fromkeys(r.policy for r in rows))
    order = list(dict.fromkeys(r.adviser for r in rows))

    def per_policy(adviser, field):
        return np.array(
            [np.mean([getattr(r, field) for r in rows if r.adviser == adviser and r.policy == p]) for p in policies]
        )

    out = []
    for a in order:
        final, steady = per_policy(a, "final_distance"), per_policy(a, "steady_state_error")
        success = per_policy(a, "success")
        reductions = (None, None, None)
        if a != baseline:
            base_final, base_steady = per_policy(baseline, "final_distance"), per_policy(baseline, "steady_state_error")
            reductions = _reductions(base_final, base_steady, final, steady)
        episodes = [r for r in rows if r.adviser == a]
        out.append(
            _summary(a, len(policies), final, steady, stats.bootstrap(stats.mean, success), reductions, episodes)
        )
    return out


def best_against_baseline(summaries: Sequence[Summary]) -> Optional[str]:
    """The adviser that beats the baseline most surely: of those whose paired interval of
    steady-state reduction lies wholly above 0, the one whose interval's lower end is highest
    (then its point); None when none beats the baseline."""
    beating = [
        s
        for s in summaries
        if s.steady_state_reduction is not None
        and np.isfinite(s.steady_state_reduction["low"])
        and s.steady_state_reduction["low"] > 0
    ]
    if not beating:
        return None
    return max(beating, key=lambda s: (s.steady_state_reduction["low"], s.steady_state_reduction["point"])).adviser


RANKING = (
    "* the adviser whose paired 95 % interval of steady-state reduction against no adviser lies highest, "
    "of those wholly above 0 (the ratio of means; the per-episode median beside it decides nothing)"
)
NO_WINNER = (
    "no adviser beat no adviser (no paired interval of steady-state reduction lies wholly above 0): none starred"
)


def episode_lengths(summaries: Sequence[Summary], steps: int, episodes: Optional[int] = None) -> str:
    """One line on how long the episodes ran and what was measured past termination; ``episodes``:
    how many episodes the summaries hold (their samples may be policies, each a mean of episodes)."""
    ended = sum(s.terminated for s in summaries)
    total = episodes if episodes is not None else sum(s.episodes for s in summaries)
    shortest = min(s.shortest for s in summaries)
    past = sum(s.steps_past_termination for s in summaries)
    text = (
        f"Episode lengths: every episode ran {steps} steps"
        if shortest == steps
        else (f"Episode lengths: **some episodes ended before {steps} steps** (the shortest ran {shortest})")
    )
    if ended:
        text += (
            f"; in {ended} of {total} episodes the env said terminated, and {past} steps in all were measured "
            "past that point (holding the goal, not approaching it)"
        )
    else:
        text += "; no env said terminated"
    diverged = sum(s.diverged for s in summaries)
    return text + (f"; **{diverged} diverged**" if diverged else "") + "."


class Tuned(NamedTuple):
    """The result of :func:`tune`."""

    chosen: Optional[str]
    """The candidate that beats no adviser most surely on the tuning episodes
    (:func:`best_against_baseline`); None when none beats it."""
    tuning: list
    """Every candidate and the baseline on the tuning episodes (Episode rows)."""
    validation: list
    """The baseline, the chosen adviser (if any) and any references on the validation episodes."""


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
    stop_at_terminated: bool = False,
    imports: Sequence[str] = (),
) -> Tuned:
    """Choose among ``candidates`` on the tuning episodes by the paired interval of steady-state
    reduction against no adviser (:func:`best_against_baseline`), then run the baseline, the
    chosen one and ``references`` on the validation episodes, which share no seed with the tuning
    ones.  One set of workers serves both."""
    shared = sorted(set(tune_seeds) & set(validation_seeds))
    if shared:
        raise BadInput(f"the tuning and validation episodes share seeds {shared[:5]}; held-out means disjoint")
    baseline = format_spec(NO_ADVISER)
    candidates = [c for c in candidates if format_spec(c) != baseline]
    if not candidates:
        raise BadInput("no candidate advisers to tune (other than no adviser)")
    check_env(env_id, steps, [*candidates, *references], policy)
    jobs = max(1, min(jobs, max(len(tune_seeds), len(validation_seeds))))
    vec = vector_env(env_id, steps, jobs, stop_at_terminated, imports)
    try:
        run = functools.partial(evaluate, env_id, policy, steps=steps, window=window, progress=progress, vec=vec)
        tuning = run([NO_ADVISER, *candidates], tune_seeds)
        chosen = best_against_baseline(summarise(tuning, baseline))
        picked = [c for c in candidates if format_spec(c) == chosen]
        others = [r for r in references if format_spec(r) not in (chosen, baseline)]
        validation = run([NO_ADVISER, *picked, *others], validation_seeds)
    finally:
        vec.close()
    return Tuned(chosen, tuning, validation)


SEARCH_BOX = {"kp": (0.25, 3.0), "ki": (0.0, 2.0), "kd": (0.0, 1.0)}
"""The gain box ``tune-policy --search`` explores (per searched gain)."""
SEARCH_GRID = 4
"""Points per gain of the search's first, coarse grid."""


def searched_gains(base) -> tuple[str, ...]:
    """Which gains a search varies for the kind of ``base``: (kp, ki, kd) for the PID kinds, (kp, ki)
    for the others (their third number, sigma, is a setting of the kind, kept from ``base``)."""
    from aac_jax.advising.specs import AdaptiveGains, Gains

    return ("kp", "ki", "kd") if isinstance(base, (Gains, AdaptiveGains)) else ("kp", "ki")


def _with(base, point: dict):
    pid = base.pid
    return base.with_gains(
        point.get("kp", pid.kp), point.get("ki", pid.ki), point.get("kd", pid.kd), getattr(pid, "T", 0.1)
    )


class Searched(NamedTuple):
    """The result of :func:`search`."""

    chosen: Optional[str]
    """The candidate that beats no adviser most surely on the tuning episodes; None if none does."""
    tuning: list
    """No adviser and every candidate tried, on the tuning episodes (Episode rows)."""
    validation: list
    """No adviser, the chosen one and any references on the held-out episodes."""
    rounds: list
    """Per round: the candidates tried, and the centre the next round refines around."""
    episodes_run: int
    """The search's cost: tuning and validation episodes run, no adviser's included."""
    traces: list
    """Every episode's per-step distance, tuning rows then validation rows."""


def search(
    env_id: str,
    policy: Callable,
    base,
    tune_seeds: Sequence[int],
    validation_seeds: Sequence[int],
    steps: int,
    window: int,
    jobs: int = 1,
    rounds: int = 2,
    references: Sequence = (),
    progress: bool = True,
    stop_at_terminated: bool = False,
    imports: Sequence[str] = (),
) -> Searched:
    """A gain search for an outside policy: a coarse grid of :data:`SEARCH_GRID` points per searched
    gain over :data:`SEARCH_BOX`, then ``rounds`` refinements, each trying the neighbours of the
    lowest mean steady-state error so far at half the previous spacing (clipped to the box), all on
    the tuning episodes; the choice among everything tried follows :func:`best_against_baseline`,
    and only it is quoted on the held-out episodes."""
    import itertools

    shared = sorted(set(tune_seeds) & set(validation_seeds))
    if shared:
        raise BadInput(f"the tuning and validation episodes share seeds {shared[:5]}; held-out means disjoint")
    if rounds < 0:
        raise BadInput(f"--search-rounds must be >= 0, got {rounds}")
    names = searched_gains(base)
    grids = {g: np.linspace(*SEARCH_BOX[g], SEARCH_GRID) for g in names}
    spacing = {g: float(grids[g][1] - grids[g][0]) for g in names}
    points = [dict(zip(names, p)) for p in itertools.product(*(grids[g] for g in names))]
    baseline = format_spec(NO_ADVISER)
    check_env(env_id, steps, [_with(base, points[0]), *references], policy)
    jobs = max(1, min(jobs, max(len(tune_seeds), len(validation_seeds))))
    vec = vector_env(env_id, steps, jobs, stop_at_terminated, imports)
    tried, tuning, record, traces = {}, [], [], []
    try:
        run = functools.partial(
            evaluate, env_id, policy, steps=steps, window=window, progress=progress, vec=vec, traces=traces
        )
        tuning += run([NO_ADVISER], tune_seeds)
        for r in range(rounds + 1):
            fresh = []
            for p in points:
                spec = _with(base, {g: float(np.round(v, 6)) for g, v in p.items()})
                if format_spec(spec) not in tried and format_spec(spec) != baseline:
                    tried[format_spec(spec)] = p
                    fresh.append(spec)
            if fresh:
                tuning += run(fresh, tune_seeds)
            means = {}
            for row in tuning:
                if row.adviser != baseline:
                    means.setdefault(row.adviser, []).append(row.steady_state_error)
            centre = min(means, key=lambda a: float(np.mean(means[a])))
            record.append({"round": r, "tried": [format_spec(s) for s in fresh], "centre": centre})
            spacing = {g: s / 2 for g, s in spacing.items()}
            around = tried[centre]
            points = [
                {g: float(np.clip(around[g] + d * spacing[g], *SEARCH_BOX[g])) for g, d in zip(names, offsets)}
                for offsets in itertools.product((-1, 0, 1), repeat=len(names))
            ]
        chosen = best_against_baseline(summarise(tuning, baseline))
        picked = [parse_spec(chosen)] if chosen else []
        others = [s for s in references if format_spec(s) not in (chosen, baseline)]
        validation = run([NO_ADVISER, *picked, *others], validation_seeds)
    finally:
        vec.close()
    return Searched(chosen, tuning, validation, record, len(tuning) + len(validation), traces)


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


def interval_text(i: dict, digits: int = 4) -> str:
    """A measured quantity's interval, in ``digits`` significant digits."""
    return stats.interval_text(i, f".{digits}g", "{point} [no interval: diverged]")


def reduction_text(i: Optional[dict]) -> str:
    """A reduction against the baseline, in per cent; the baseline's own row says so."""
    return "baseline" if i is None else stats.interval_text(i)


def format_summaries(summaries: Sequence[Summary], highlight: Optional[str] = None) -> str:
    """A Markdown table of :func:`summarise`'s rows; ``highlight`` is marked with a star."""
    lines = [
        "| adviser | episodes | final distance [95 % CI] | reduction | steady-state error [95 % CI] | "
        "reduction (ratio of means) | median per-episode reduction | success [95 % CI] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in summaries:
        star = " *" if s.adviser == highlight else ""
        count = f"{s.episodes}" + (f" ({s.diverged} diverged)" if s.diverged else "")
        median = "" if s.steady_state_reduction is None else reduction_text(s.steady_state_median_reduction)
        lines.append(
            f"| {label_of(s.adviser)}{star} | {count} | {interval_text(s.final_distance)} | {reduction_text(s.final_reduction)} | "
            f"{interval_text(s.steady_state_error)} | {reduction_text(s.steady_state_reduction)} | {median} | {interval_text(s.success, 2)} |"
        )
    return "\n".join(lines)
