"""The ``aac-jax`` commands that train, sweep, evaluate, design and render.

Each command is a frozen dataclass: its fields are the flags (tyro builds them, with each
field's docstring as the help) and ``run()`` does the work, returning the exit status.  Bad
input raises BadInput (aac_jax.errors), which the CLI prints as one line with exit status 2.  The MAVLink
commands are in :mod:`aac_jax.deploy.commands`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
import sys
from typing import Annotated, Literal, Optional, Sequence

import tyro

from aac_jax import agents as agents_lib
from aac_jax.advising.specs import PAPER_EVAL, spec_of
from aac_jax.core import config as config_lib
from aac_jax.design.stability import PROBE
from aac_jax.errors import BadInput
from aac_jax.files import read_json
from aac_jax.run import flags


def _command_line() -> str:
    return "aac-jax " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def _json_target(path: Optional[str], overwrite: bool) -> Optional[str]:
    """A --json file checked before any work (see outputs.file_target)."""
    from aac_jax import files

    return files.file_target(path, overwrite, "--json") if path else None


def _write_json(path: str, payload: dict, what: str) -> None:
    from aac_jax import files

    files.write_json_file(path, payload, what)
    print(f"wrote {path}")


def _print_sync_hint(settings, out_dir) -> None:
    from aac_jax.run import tracking

    hint = tracking.sync_hint(settings, out_dir)
    if hint:
        print(hint)


def _not_the_writer() -> str:
    import jax

    return f"process {jax.process_index()} of {jax.process_count()}: process 0 writes the outputs"


def warn_unstable(model_path: Optional[str], gains, envs: Optional[Sequence[str]] = None) -> None:
    """Print a warning for each adviser the model predicts unstable; changes nothing.  ``envs``: the
    envs the advisers will run on, which must be the one the model was identified on (a model is
    an actor's error dynamics on its env: another env's says nothing about these advisers)."""
    if not model_path:
        return
    from aac_jax.design import stability

    if not os.path.isfile(model_path):
        raise BadInput(f"stability model {model_path!r} does not exist (write one with aac-jax stability)")
    model = stability.load_model(model_path)
    saved = read_json(model_path, "stability model")
    other = sorted(set(envs or ()) - {saved.get("env")})
    if other:
        raise BadInput(
            f"stability model {model_path} was identified on {saved.get('env') or 'an env it does not name'}, not on "
            f"{', '.join(other)}: identify one on the run's env (aac-jax stability --run DIR)"
        )
    for line in stability.unstable_warnings(model, list(gains), saved.get("min_r2", PROBE.min_r2), saved.get("dims")):
        print(f"{line} (model: {model_path})", file=sys.stderr)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CompiledCommand(flags.PluginFlags):
    """Flags of every command that compiles a program."""

    compile_cache: Optional[str] = None
    """Persistent compilation cache folder (default ~/.cache/aac-jax/xla)."""
    no_compile_cache: bool = False
    """Compile everything afresh, and cache nothing."""

    def enable_cache(self) -> None:
        if not self.no_compile_cache:
            from aac_jax.xla import compile_cache

            compile_cache.enable(self.compile_cache)


@dataclasses.dataclass(frozen=True, kw_only=True)
class WandbFlags:
    """Flags of the commands that train: optional Weights & Biases logging (aac_jax.run.tracking)."""

    wandb: bool = False
    """Also log to Weights & Biases (pip install -e '.[tracking]'): one run per seed, with the config and
    the curves, grouped by setting (a sweep: by cell)."""
    wandb_project: str = "aac-jax"
    """The W&B project."""
    wandb_entity: Optional[str] = None
    """The W&B entity (user or team); default: W&B's own default."""
    wandb_name: Optional[str] = None
    """Prefix of the W&B run names (default: the output folder's name)."""
    wandb_mode: Optional[Literal["online", "offline", "disabled"]] = None
    """online, offline (no network: the runs are written under <out>/wandb, for wandb sync) or disabled;
    default: W&B's own setting (WANDB_MODE)."""

    def wandb_settings(self):
        from aac_jax.run import tracking

        if not self.wandb:
            return None
        return tracking.Settings(self.wandb_project, self.wandb_entity, self.wandb_name, self.wandb_mode)


def base_config(path: Optional[str]) -> config_lib.TrainConfig:
    """The config ``--config`` starts from (a run's folder, or its config.json under any name), else the defaults."""
    if not path:
        return config_lib.TrainConfig()
    from aac_jax.run import checkpoint

    return checkpoint.load_config(path)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Train(CompiledCommand, WandbFlags):
    """Train an off-policy agent (SAC by default; --algo), with or without HER and a training adviser, on an env, vmapped over seeds, and evaluate
    every evaluation adviser on the same weights; writes a run directory."""

    config: Annotated[config_lib.TrainConfig, tyro.conf.OmitArgPrefixes] = config_lib.TrainConfig()
    seeds: flags.PositiveInt = 1
    """Number of seeds trained together; >= 1."""
    seed: flags.Int = 1
    """First seed number (seeds are seed..seed+N-1, all in [0, 2^32))."""
    out: Optional[str] = None
    """Run directory to write (default: runs/<env>-<her>)."""
    overwrite: bool = False
    """Replace a non-empty --out."""
    no_progress: bool = False
    """No progress bar."""
    config_file: Annotated[Optional[str], tyro.conf.arg(name="config")] = None
    """Start from the config.json of an earlier run (the other flags override it)."""
    devices: Optional[flags.Devices] = None
    """Split the seeds over all or N devices (of every host); default: one device, unsharded."""
    stability_model: Optional[str] = None
    """Warn when an evaluation adviser is unstable under this model (STABILITY_JSON from aac-jax stability)."""
    checkpoint_every: flags.PositiveInt = 10
    """Chunks (evaluation intervals) between progress checkpoints of the whole state, kept in the
    partial output folder so that a killed run continues with --resume; >= 1."""
    resume: bool = False
    """Continue an interrupted train from its last progress checkpoint (the same command, --resume added)."""

    def interrupted(self) -> str:
        """What Ctrl-C or SIGTERM leaves: the run's progress, kept to be resumed, if any was checkpointed."""
        from aac_jax.run import outputs, progress

        out = self.out or os.path.join("runs", f"{self.config.env}-{self.config.her}")
        partial = outputs.partial_dir(out)
        if not os.path.isdir(partial) or progress.latest(partial) is None:
            return "no output written"
        return f"the run's progress is kept in {partial}; continue it with the same command and --resume"

    def run(self) -> int:
        from aac_jax import files
        from aac_jax.run import driver
        from aac_jax.xla import sharding

        config = self.config
        files.check_out_text(self.out, "--out")
        devices = sharding.parse_devices(self.devices)
        warn_unstable(self.stability_model, config.hyper.eval_advisers, [config.env])
        seeds = range(self.seed, self.seed + self.seeds)  # a range: driver.run checks its ends, never lists a huge one
        out = self.out or os.path.join("runs", f"{config.env}-{config.her}")
        result = driver.run(
            config,
            seeds,
            out,
            overwrite=self.overwrite,
            show_progress=not self.no_progress,
            command=_command_line(),
            devices=devices,
            wandb=self.wandb_settings(),
            checkpoint_every=self.checkpoint_every,
            resume=self.resume,
        )
        print(
            f"\n{config.env}, {agents_lib.run_label(config.algo, config.her)}, HER={config.her}, training adviser "
            f"{config.hyper.train_adviser.label}, "
            f"{len(seeds)} seeds, final evaluation ({result.wall_time:.0f} s, {result.compile_time:.0f} s of it "
            "compiling):"
        )
        print(result.table)
        print(f"\nwrote {result.out_dir}" if result.out_dir else f"\n{_not_the_writer()}")
        _print_sync_hint(self.wandb_settings(), result.out_dir)
        if result.diverged:
            from aac_jax.run import results

            print(
                f"warning: {len(result.diverged)} of {len(seeds)} runs diverged (see above); "
                f"exit status {results.DIVERGED_EXIT}",
                file=sys.stderr,
            )
            return results.DIVERGED_EXIT
        return 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sweep(CompiledCommand, WandbFlags):
    """Run every (HER, training adviser, seed) cell of a sweep spec, one vmapped program per env,
    evaluating every evaluation adviser on the same weights.  Writes runs/<name>/ with
    RESULTS.md, results.json, curves.png and per-env checkpoints and metrics."""

    spec: Annotated[str, tyro.conf.Positional, tyro.conf.arg(metavar="SPEC")]
    """Spec file, e.g. experiments/paper (or experiments/paper.toml)."""
    out: Optional[str] = None
    """Output directory (default runs/<spec name>)."""
    overwrite: bool = False
    """Replace a non-empty --out."""
    no_progress: bool = False
    """No progress bar."""
    resume: bool = False
    """Continue an interrupted sweep from its last progress checkpoint (same spec)."""
    checkpoint_every: flags.PositiveInt = 10
    """Episodes between progress checkpoints of the env in flight; >= 1."""
    devices: Optional[flags.Devices] = None
    """Split the cells over all or N devices (of every host); default: one device, unsharded."""
    stability_model: Optional[str] = None
    """Warn when an evaluation adviser is unstable under this model (STABILITY_JSON from aac-jax stability)."""

    def interrupted(self) -> str:
        """What Ctrl-C or SIGTERM leaves: the interrupted sweep, kept to be resumed."""
        from aac_jax.run import outputs
        from aac_jax.run.sweep import spec as sweep_spec

        out = self.out or os.path.join("runs", sweep_spec.load_spec(self.spec).name)
        partial = outputs.partial_dir(out)
        if not os.path.isdir(partial):
            return "no output written"
        return (
            f"the sweep's progress is kept in {partial}; continue it with: aac-jax sweep {self.spec} --out {out} "
            "--resume (or start again with --overwrite)"
        )

    def run(self) -> int:
        from aac_jax import files
        from aac_jax.run.sweep import run as sweep_run
        from aac_jax.run.sweep import spec as sweep_spec
        from aac_jax.xla import sharding

        files.check_out_text(self.out, "--out")
        spec = sweep_spec.load_spec(self.spec)
        devices = sharding.parse_devices(self.devices)
        warn_unstable(self.stability_model, [spec_of(g) for g in spec.eval_advisers], spec.envs)
        out = self.out or os.path.join("runs", spec.name)
        meta = sweep_run.run_sweep(
            spec,
            out,
            overwrite=self.overwrite,
            show_progress=not self.no_progress,
            command=_command_line(),
            resume=self.resume,
            checkpoint_every=self.checkpoint_every,
            devices=devices,
            wandb=self.wandb_settings(),
        )
        if not sharding.is_writer():
            print(_not_the_writer())
            return 0
        with open(os.path.join(out, "RESULTS.md")) as f:
            print(f.read())
        print(f"wrote {os.path.abspath(out)} ({meta['wall_time_s']:.0f} s)")
        _print_sync_hint(self.wandb_settings(), out)
        from aac_jax.run.sweep import report

        diverged = sum(len(runs) for runs in report.diverged_cells(meta).values())
        if diverged:  # a result of the sweep, in its tables; the exit stays 0 so the grid's other cells count
            print(f"warning: {diverged} of the sweep's runs diverged (RESULTS.md lists them)", file=sys.stderr)
        return 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Eval(CompiledCommand):
    """Evaluate the final weights of a train run or of every cell of a sweep (runs/<sweep>) on the
    env's fixed evaluation episodes, under each --eval-adviser, without training."""

    run_dir: Annotated[str, tyro.conf.arg(name="run")]
    """A run directory of aac-jax train or aac-jax sweep."""
    eval_adviser: Annotated[tuple[flags.GainsFlag, ...], tyro.conf.UseAppendAction]
    """An adviser to evaluate."""
    env_set: Annotated[tuple[flags.NameValue, ...], tyro.conf.UseAppendAction] = ()
    """Change an env config field at evaluation only (model mismatch), e.g. mass=0.65; repeat for more."""
    perturb: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """An evaluation-time perturbation NAME=VALUE: actuator_gain, input_disturbance, observation_noise,
    noise_seed (envs/perturbed.py); repeat for more."""
    json: Optional[str] = None
    """Also write the rows to this JSON file (an object with "rows")."""
    overwrite: bool = False
    """Replace an existing --json file that aac-jax did not write."""

    def run(self) -> int:
        from aac_jax.envs import perturbed
        from aac_jax.run import reevaluate

        if not self.eval_adviser:
            raise BadInput("give at least one --eval-adviser KP,KI,KD[,T]")
        json_path = _json_target(self.json, self.overwrite)
        perturbation = perturbed.parse(self.perturb) if self.perturb else None
        if self.env_set or perturbation is not None:
            what = [f"{k}={v}" for k, v in self.env_set] + ([perturbation.label] if perturbation else [])
            print(f"evaluated under: {', '.join(what)} (training saw none of it)")
        rows = []
        for run_dir in reevaluate.run_dirs(self.run_dir):
            model_path = os.path.join(run_dir, "stability.json")
            if os.path.isfile(model_path):
                warn_unstable(model_path, self.eval_adviser)
            rows += reevaluate.evaluate_dir(run_dir, list(self.eval_adviser), self.env_set, perturbation)
        print(reevaluate.format_rows(rows))
        if json_path:
            _write_json(json_path, {"rows": rows}, "aac-jax eval rows")
        return 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class DesignCommand(CompiledCommand):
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
        from aac_jax.run import saved

        json_path = _json_target(self.json, self.overwrite)
        if not 0 <= self.skip <= self.steps - 3:
            raise BadInput(f"--skip must be in [0, --steps - 3 = {self.steps - 3}], got {self.skip}")
        probe = stability.ProbeSettings(self.episodes, self.steps, self.amplitude, self.hold, self.skip, self.min_r2)
        dims = list(self.dims) if self.dims is not None else None
        program, run, _, model, dims = saved.identify_run(self.run_dir, self.cell, self.seed, probe, dims)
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
            _write_json(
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
        from aac_jax.run import saved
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
        json_path = _json_target(self.json, self.overwrite)
        dims = list(self.dims) if self.dims is not None else None
        tuned = saved.tune_run(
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
            _write_json(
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
class Render(CompiledCommand):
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


@dataclasses.dataclass(frozen=True, kw_only=True)
class Envs(flags.PluginFlags):
    """List the registered environments (installed plug-ins' and --plugin's included) and their spaces."""

    json: bool = False
    """Print JSON."""

    def run(self) -> int:
        from aac_jax import envs

        listing = {}
        for name in envs.names():
            try:
                listing[name] = dict(envs.make(name).spaces(), variants=list(envs.variants(name)))
            except BadInput as err:  # an env whose optional dependency is not installed: listed, with what it needs
                listing[name] = {"unavailable": str(err)}
        if self.json:
            print(json.dumps(listing, indent=2))
            return 0
        for name, spaces in listing.items():
            if "unavailable" in spaces:
                print(f"{name}: not available here: {spaces['unavailable']}")
                continue
            print(
                f"{name}: observation {spaces['observation']}, goal {spaces['goal']}, action {spaces['action']} "
                f"in [-1, 1], dt {spaces['dt']} s, {spaces['max_steps']} steps, "
                f"{spaces['eval_episodes']} evaluation episodes; variants: {', '.join(spaces['variants'])}"
            )
        return 0
