"""The adviser-design tools on a saved run (``aac-jax stability``, ``aac-jax tune``).

Both read a run directory (``aac-jax train``'s, or one env's folder of a sweep), pick one
trained actor (``cell``: the index of the seed or sweep cell), and work on its weights.
``identify_run`` identifies the actor's error model and saves it as ``stability.json`` in
the run directory; ``tune_run`` searches PID gains on the same weights.
"""

from __future__ import annotations

import dataclasses
import os
from typing import NamedTuple

import jax
import numpy as np

from aac_jax.advising.specs import PAPER_EVAL
from aac_jax.design import stability as st
from aac_jax.errors import BadInput
from aac_jax.files import read_json
from aac_jax.run.checkpoint import load_actor


def identify_run(run_dir: str, cell: int = 0, seed: int = 0, probe: st.ProbeSettings = st.PROBE, dims=None):
    """Identify the error model of one trained actor and save it as ``stability.json`` beside its
    checkpoint, with the dimensions judged (checked first), the fit threshold ``probe.min_r2`` and the
    probe's settings.

    Returns ``(program, run, actor params, model, judged dims)``.
    """
    program, run, params = load_actor(run_dir, cell)
    dims = st.judged_dims(program.env.goal_size, program.env.steady_state_dims if dims is None else dims)
    model = st.identify(program.agent.policy(params), program.env, jax.random.PRNGKey(seed), probe)
    settings = dataclasses.asdict(probe)
    min_r2 = settings.pop("min_r2")
    st.save_model(
        os.path.join(run_dir, st.MODEL_FILE),
        model,
        {
            "cell": cell,
            "run": run,
            "env": program.config.env,
            "dims": dims,
            "min_r2": min_r2,
            "probe": {"seed": seed, **settings},
        },  # fmt: skip
    )
    return program, run, params, model, dims


class EpisodeSet(NamedTuple):
    """Episodes drawn from an env's own reset distribution: the PRNG seed, the count and their goals."""

    seed: int
    episodes: int
    keys: np.ndarray
    goals: np.ndarray

    def record(self) -> dict:
        """What the tune output keeps of the set (JSON-ready)."""
        return {"seed": self.seed, "episodes": self.episodes, "goals": self.goals.tolist()}


def episode_set(env, seed: int, episodes: int) -> EpisodeSet:
    """``episodes`` episodes of ``env.reset``, from the keys of ``PRNGKey(seed)`` split."""
    if episodes < 1:
        raise BadInput(f"an episode set needs at least one episode, got {episodes}")
    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    goals = jax.vmap(lambda k: env.reset(k).obs.desired_goal)(keys)
    return EpisodeSet(int(seed), int(episodes), np.asarray(keys), np.asarray(goals, np.float64))


class TuneResult(NamedTuple):
    """``tune_run``'s answer: the grid searched on the tuning set and re-run on the validation set."""

    tuning: st.SearchResult
    validation: st.SearchResult
    tuning_set: EpisodeSet
    validation_set: EpisodeSet
    model: st.ErrorModel
    size: int
    """Gain sets of the grid; the paper's evaluation gains follow them in both results."""
    program: object
    dims: list


def tune_run(
    run_dir: str,
    kp,
    ki,
    kd,
    T: float = 0.1,
    cell: int = 0,
    dims=None,
    min_r2: float = st.PROBE.min_r2,
    horizon=None,
    batch_size: int = 64,
    seed: int = 0,
    devices=None,
    adviser=None,
    tune_seed: int = 1,
    tune_episodes: int = 10,
    validation_seed: int = 2,
    validation_episodes: int = 20,
) -> TuneResult:
    """Search the (kp x ki x kd) grid, plus the paper's evaluation gains, on one trained actor:
    on a tuning set of episodes, then again on a disjoint validation set, both drawn from the
    env's own reset distribution with their own seeds.  Choose on ``tuning``; quote ``validation``.

    ``adviser`` is the spec whose kind every grid point keeps (a PID by default; an
    ``AdaptiveGains`` keeps its rate and bound).  Uses the run's ``stability.json`` (and its
    judged ``dims`` when ``dims`` is None) when it was identified for the same cell, else
    identifies (and saves) the model first (``seed`` is the identification's probe seed).
    """
    if tune_seed == validation_seed:
        raise BadInput(f"the tuning and validation sets need different seeds, got {tune_seed} for both")
    path = os.path.join(run_dir, st.MODEL_FILE)
    model = None
    if os.path.isfile(path):
        saved = read_json(path, "stability model")
        if isinstance(saved, dict) and saved.get("cell") == cell:
            model = st.load_model(path)
            # the dimensions and fit threshold chosen with aac-jax stability, unless given here
            dims = saved.get("dims") if dims is None else dims
    if model is None:
        program, _, params, model, _ = identify_run(
            run_dir, cell, seed=seed, probe=dataclasses.replace(st.PROBE, min_r2=min_r2), dims=dims
        )
    else:
        program, _, params = load_actor(run_dir, cell)
    if dims is None:  # the dimensions the env's steady-state error measures, as the verdicts elsewhere judge
        dims = program.env.steady_state_dims
    config = program.config
    horizon = int(horizon or config.eval_horizon)
    window = min(config.steady_state_window, horizon)
    tuning_set = episode_set(program.env, tune_seed, tune_episodes)
    validation_set = episode_set(program.env, validation_seed, validation_episodes)
    shared = np.all(np.isclose(tuning_set.goals[:, None, :], validation_set.goals[None, :, :]), axis=-1)
    if shared.any():
        raise BadInput("the tuning and validation sets share a goal; choose other seeds")
    gkp, gki, gkd = st.gain_grid(kp, ki, kd)
    size = gkp.size
    gkp, gki, gkd = (np.append(g, p) for g, p in zip((gkp, gki, gkd), PAPER_EVAL[:3]))
    search = st.make_gain_search(
        program.env,
        program.agent.policy,
        horizon,
        window,
        batch_size,
        config.settle_band,
        devices=devices,
        adviser=adviser,
        random_episodes=True,
    )
    results = [
        st.search_gains(search, params, model, gkp, gki, gkd, T, min_r2, dims, episodes=s.keys)
        for s in (tuning_set, validation_set)
    ]
    used_dims = st.judged_dims(len(model.a0), dims)
    return TuneResult(results[0], results[1], tuning_set, validation_set, model, size, program, used_dims)
