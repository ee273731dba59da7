"""The adviser-design tools on a saved run, and their commands (``aac-jax stability``, ``tune``, ``render``).

Both read a run directory (``aac-jax train``'s, or one env's folder of a sweep), pick one
trained actor (``cell``: the index of the seed or sweep cell), and work on its weights.
``identify_run`` identifies the actor's error model and saves it as ``stability.json`` in
the run directory; ``tune_run`` searches PID gains on the same weights.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Annotated, Literal, NamedTuple, Optional

import jax
import numpy as np
import tyro

from aac_jax.advising.specs import PAPER_EVAL, spec_of
from aac_jax.design import stability as st
from aac_jax.design.stability import PROBE
from aac_jax.errors import BadInput
from aac_jax.files import read_json
from aac_jax.run import commands, flags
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


@dataclasses.dataclass(frozen=True, kw_only=True)
class DesignCommand(commands.CompiledCommand):
    """Flags of the adviser-design commands, which work on one trained actor of a saved run."""

    run_dir: Annotated[str, tyro.conf.arg(name="run")]
    """A run directory of aac-jax train, or one env's folder of a sweep (runs/<sweep>/<env>)."""
    cell: flags.Int = 0
    """Which trained actor: index of the seed or sweep cell, in [0, runs in the folder)."""
    dims: Optional[flags.Dims] = None
    """Goal dimensions the verdict covers, each in [0, goal size) (default all)."""
    min_r2: flags.UnitInterval = PROBE.min_r2
    """Below this R^2 of any judged dimension, no verdict is given; in (0, 1] (an R^2 is at most 1)."""
    seed: flags.Int = 0
    """Seed of the probing rollouts; any integer."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Stability(DesignCommand):
    """Roll out one trained actor with small probing shifts of the synthetic error, fit the paper's
    second-order error model per goal dimension (a0, a1, B, a constant disturbance) by least
    squares, and print it with the Routh-Hurwitz stable region.  Saves <run>/stability.json,
    which aac-jax eval (and train/sweep --stability-model) warn from."""

    episodes: flags.PositiveInt = PROBE.episodes
    """Probing rollouts; >= 1."""
    steps: flags.PositiveInt = PROBE.steps
    """Steps per probing rollout; >= 1."""
    amplitude: flags.FiniteFloat = PROBE.amplitude
    """Probe amplitude added to the synthetic error; a finite number."""
    hold: flags.PositiveInt = PROBE.hold
    """Steps each probe level is held; >= 1."""
    skip: flags.Int = PROBE.skip
    """Initial transient steps left out of the fit; in [0, --steps - 3]."""
    json: Optional[str] = None
    """Also write the model and verdicts to this JSON file."""
    overwrite: bool = False
    """Replace an existing --json file that aac-jax did not write."""

    def run(self) -> int:
        from aac_jax.design import stability, tune

        json_path = commands.json_target(self.json, self.overwrite)
        if not 0 <= self.skip <= self.steps - 3:
            raise BadInput(f"--skip must be in [0, --steps - 3 = {self.steps - 3}], got {self.skip}")
        probe = stability.ProbeSettings(self.episodes, self.steps, self.amplitude, self.hold, self.skip, self.min_r2)
        dims = list(self.dims) if self.dims is not None else None
        program, run, _, model, dims = identify_run(self.run_dir, self.cell, self.seed, probe, dims)
        path = os.path.join(self.run_dir, stability.MODEL_FILE)
        print(f"{program.config.env}, run {self.cell} ({run}): identified error model e'' = a0 e + a1 e' + B eps + d\n")
        print(tune.format_model(model, dims, self.min_r2))
        print("\nstable region (Routh-Hurwitz, per dimension, b = B_ii):")
        print("\n".join("  " + line for line in stability.stable_region(model)))
        gains = list(program.config.hyper.eval_advisers)
        if PAPER_EVAL not in gains:
            gains.append(PAPER_EVAL)
        print(f"\nverdicts (dims {','.join(map(str, dims))}):")
        print("\n".join("  " + line for line in tune.verdict_lines(model, gains, dims, self.min_r2)))
        print(f"\nwrote {path}")
        if json_path:
            verdicts = {g.label: str(stability.model_verdict(model, *g[:3], self.min_r2, dims)[0]) for g in gains}
            commands.write_json_output(
                json_path,
                {
                    "model": model.to_dict(),
                    "dims": dims,
                    "verdicts": verdicts,
                    "tracking_rho": stability.command_tracking(model.tracking_gain())[0],
                },
                "aac-jax stability",
            )
        return 0


def _tune_labels(template, result, best: int, T: float) -> tuple[str, str, str]:
    """``tune``'s words for its kind, its baseline row (the paper's evaluation gains, inside the tuned
    kind where there is one) and its best gain set (the whole spec of a kind)."""
    if template is None:
        gains = f"Kp={result.kp[best]:.4g} Ki={result.ki[best]:.4g} Kd={result.kd[best]:.4g}"
        return "", f"the paper's evaluation gains, {PAPER_EVAL.label}", gains
    best_spec = template.with_gains(float(result.kp[best]), float(result.ki[best]), float(result.kd[best]), float(T))
    return (
        f", adviser kind {template.label} (gains from the grid)",
        f"the paper's evaluation gains in this kind, {template.with_gains(*PAPER_EVAL).label}",
        f"{best_spec.label} (the kind's other settings as given)",
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class Tune(DesignCommand):
    """Evaluate every (Kp, Ki, Kd) of a grid on a trained actor's weights, with the steady-state
    error, ITAE, overshoot and the Routh-Hurwitz verdict under the run's identified error model
    (identified first if needed); print the best stable gains and write a heatmap over (Kp, Ki)
    at the best Kd.  --dims defaults to the dimensions judged by aac-jax stability for this cell."""

    kp: str = "0.5:3:0.25"
    """Kp values: start:stop:step or one number."""
    ki: str = "0:0.5:0.05"
    """Ki values."""
    kd: str = "0:0.5:0.05"
    """Kd values."""
    T: flags.FiniteFloat = 0.1
    """Derivative filter constant; > 0."""
    adviser: Optional[flags.GainsFlag] = None
    """The adviser kind the grid varies the gains of, e.g. adaptive:1.3,0.1,0.1,0.1,1,2 keeps its rate
    and bound (its gains are replaced by the grid's); default: a PID."""
    tune_episodes: flags.PositiveInt = 10
    """Episodes of the tuning set (drawn from the env's reset distribution) that the gains are chosen on."""
    tune_seed: flags.Int = 1
    """PRNG seed of the tuning set; any integer."""
    validation_episodes: flags.PositiveInt = 20
    """Episodes of the validation set, disjoint from the tuning set; the chosen gains are quoted on it."""
    validation_seed: flags.Int = 2
    """PRNG seed of the validation set; any integer but --tune-seed."""
    horizon: Optional[flags.PositiveInt] = None
    """Rollout steps, >= 1 (default: the run's eval horizon)."""
    top: flags.PositiveInt = 5
    """Rows of the printed ranking; >= 1."""
    out: Optional[str] = None
    """Heatmap PNG (default <run>/tune_heatmap.png)."""
    json: Optional[str] = None
    """Also write every gain set's metrics, on both sets, and the sets themselves to this JSON file."""
    overwrite: bool = False
    """Replace an existing --out or --json file that aac-jax did not write."""
    devices: Optional[flags.Devices] = None
    """Split the gain sets over all or N devices; default: one device, unsharded."""

    def run(self) -> int:
        from aac_jax import files
        from aac_jax.design import stability, tune
        from aac_jax.xla import sharding

        devices = sharding.parse_devices(self.devices)
        kp, ki, kd = (stability.parse_range(getattr(self, n), n) for n in ("kp", "ki", "kd"))
        stability.check_grid_size(kp, ki, kd)
        if not self.T > 0:
            raise BadInput(f"--T must be > 0, got {self.T}")
        if self.tune_seed == self.validation_seed:
            raise BadInput(f"--tune-seed and --validation-seed must differ, got {self.tune_seed} for both")
        if not os.path.isdir(self.run_dir):  # before the default --out inside it is checked
            raise BadInput(f"run directory {self.run_dir!r} does not exist")
        out = self.out or os.path.join(self.run_dir, "tune_heatmap.png")
        if not out.endswith(".png"):
            raise BadInput(f"--out must be a .png file, got {out!r}")
        out = files.file_target(out, self.overwrite, "--out")
        json_path = commands.json_target(self.json, self.overwrite)
        dims = list(self.dims) if self.dims is not None else None
        tuned = tune_run(
            self.run_dir,
            kp,
            ki,
            kd,
            self.T,
            self.cell,
            dims,
            self.min_r2,
            self.horizon,
            seed=self.seed,
            devices=devices,
            adviser=self.adviser,
            tune_seed=self.tune_seed,
            tune_episodes=self.tune_episodes,
            validation_seed=self.validation_seed,
            validation_episodes=self.validation_episodes,
        )
        result, validation, size, program = tuned.tuning, tuned.validation, tuned.size, tuned.program
        best = result.best()
        template = spec_of(self.adviser) if self.adviser is not None else None
        kind, baseline, chosen = _tune_labels(template, result, best, self.T)
        print(
            f"{program.config.env}, run {self.cell}: {size} gain sets (+ {baseline}){kind}, "
            f"T = {self.T:g}; chosen on a tuning set of {self.tune_episodes} episodes (seed {self.tune_seed}), "
            f"quoted on a validation set of {self.validation_episodes} (seed {self.validation_seed})\n"
        )
        print(tune.format_search(result, size, self.top, validation, baseline))
        print("\ntuning set, " + tune.agreement(result, size))
        print("validation set, " + tune.agreement(validation, size))
        val = validation.metrics["steady_state_error"]
        print(
            f"\nbest {'stable ' if result.verdict[best] == stability.STABLE else ''}gains on the tuning set: "
            f"{chosen}\n"
            f"  tuning set:     steady-state error {result.metrics['steady_state_error'][best]:.4g}, against "
            f"{result.metrics['steady_state_error'][-1]:.4g} for {baseline}\n"
            f"  validation set: steady-state error {val[best]:.4g}, against {val[-1]:.4g} for {baseline}"
        )
        tune.heatmap(out, result, size, kp, ki, kd, tuned.model, tuned.dims, self.min_r2)
        print(f"wrote {out}")
        if json_path:
            commands.write_json_output(
                json_path,
                {
                    "kp": result.kp.tolist(),
                    "ki": result.ki.tolist(),
                    "kd": result.kd.tolist(),
                    "T": result.T,
                    "adviser": None if self.adviser is None else list(spec_of(self.adviser)),
                    "verdict": result.verdict.tolist(),
                    "best": best,
                    "tuning_set": tuned.tuning_set.record(),
                    "validation_set": tuned.validation_set.record(),
                    "metrics": {k: v.tolist() for k, v in result.metrics.items()},
                    "validation_metrics": {k: v.tolist() for k, v in validation.metrics.items()},
                },
                "aac-jax tune",
            )
        return 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Render(commands.CompiledCommand):
    """Roll out a trained policy (or a random one) on a fixed evaluation episode and write a
    video; says which renderer was used."""

    out: str
    """Output .gif or .mp4."""
    run_dir: Annotated[Optional[str], tyro.conf.arg(name="run")] = None
    """A run directory of aac-jax train, or one env's folder of a sweep (runs/<sweep>/<env>)."""
    env: Optional[str] = None
    """Env name (default: the run's; required without --run)."""
    overwrite: bool = False
    """Replace an existing --out file that aac-jax did not write."""
    cell: flags.Int = 0
    """Which of the run's seeds or cells to show, in [0, runs in the folder)."""
    episode: flags.Int = 0
    """Index in the env's fixed evaluation set, in [0, evaluation episodes)."""
    eval_adviser: Optional[flags.GainsFlag] = None
    """Adviser in front of the policy (default none)."""
    steps: Optional[flags.PositiveInt] = None
    """Rollout length, >= 1 (default min(300, the episode limit))."""
    backend: Literal["auto", "mujoco", "matplotlib"] = "auto"
    """Renderer: MuJoCo offscreen, matplotlib, or auto (MuJoCo when it can)."""

    def run(self) -> int:
        import jax

        from aac_jax import envs, files
        from aac_jax.advising import adviser as adviser_lib
        from aac_jax.design import render
        from aac_jax.run import checkpoint

        if not self.out.endswith((".gif", ".mp4")):
            raise BadInput(f"--out must end in .gif or .mp4, got {self.out!r}")
        out = files.file_target(self.out, self.overwrite, "--out")
        if self.cell < 0 or (self.cell and not self.run_dir):
            raise BadInput(
                f"--cell must be in [0, runs in --run), got {self.cell}" + ("" if self.run_dir else " without --run")
            )
        if self.run_dir:
            program, seeds, actors = checkpoint.load_actors(self.run_dir)
            if self.env and self.env != program.config.env:
                raise BadInput(f"--env {self.env!r} does not match the run's env {program.config.env!r}")
            if not 0 <= self.cell < len(seeds):
                raise BadInput(f"--cell must be in [0, {len(seeds)}), got {self.cell}")
            env = program.env
            params = jax.tree.map(lambda leaf: leaf[self.cell], actors)
            act = program.agent.policy(params)
            policy = lambda x, key: act(x)  # noqa: E731
            what = f"run {seeds[self.cell]} of {self.run_dir}"
        elif self.env:
            env = envs.make(self.env)
            policy = lambda x, key: jax.random.uniform(key, (env.action_size,), minval=-1, maxval=1)  # noqa: E731
            what = "a random policy"
        else:
            raise BadInput("render needs --run RUN_DIR or --env NAME")
        pid = adviser_lib.build(self.eval_adviser) if self.eval_adviser else None
        used = render.render(
            env, policy, out, adviser=pid, episode=self.episode, steps=self.steps, backend=self.backend
        )
        print(f"wrote {out}: {env.name}, {what}, evaluation episode {self.episode}, rendered with {used}")
        return 0
