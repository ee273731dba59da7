"""The ``aac-jax`` commands that train, sweep, evaluate and list the envs.

Each command is a frozen dataclass: its fields are the flags (tyro builds them, with each
field's docstring as the help) and ``run()`` does the work, returning the exit status.  Bad
input raises BadInput (aac_jax.errors), which the CLI prints as one line with exit status 2.  The
design commands on a saved run (stability, tune, render) are in :mod:`aac_jax.run.saved`, the
outside policies' in :mod:`aac_jax.outside.commands`, the MAVLink ones in :mod:`aac_jax.deploy.commands`.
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
from aac_jax.advising.specs import spec_of
from aac_jax.core import config as config_lib
from aac_jax.design.stability import PROBE
from aac_jax.errors import BadInput
from aac_jax.files import read_json
from aac_jax.run import flags


def command_line() -> str:
    return "aac-jax " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def json_target(path: Optional[str], overwrite: bool) -> Optional[str]:
    """A --json file checked before any work (see outputs.file_target)."""
    from aac_jax import files

    return files.file_target(path, overwrite, "--json") if path else None


def write_json_output(path: str, payload: dict, what: str) -> None:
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
            command=command_line(),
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
            command=command_line(),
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
        json_path = json_target(self.json, self.overwrite)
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
            write_json_output(json_path, {"rows": rows}, "aac-jax eval rows")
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
