"""The ``aac-jax`` command line.

Commands:
  train   train SAC / SAC+HER with a training adviser, evaluate every evaluation adviser
  render  write a GIF/MP4 of an evaluation rollout (MuJoCo offscreen, or matplotlib)
  envs    list the registered environments and their spaces

Every field of TrainConfig and Hyperparameters is a flag (``--total-steps``,
``--q-lr`` ...), documented from the field's docstring.  Errors in the input end
with one line on stderr, exit status 2, and no output directory.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shlex
import sys

from aac_jax.core import adviser as adviser_lib
from aac_jax.core import config as config_lib
from aac_jax.core.gains import Gains

_SPECIAL = {"env_overrides", "hyper", "hidden_sizes", "train_adviser", "eval_advisers", "her_relabel_prob"}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _bool(text: str) -> bool:
    low = str(text).lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true/false, got {text!r}")


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _gains(text: str):
    try:
        return Gains.parse(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _positive_float(text: str) -> float:
    value = _finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value:g}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _add_dataclass_flags(parser, cls, group_title):
    group = parser.add_argument_group(group_title)
    docs = config_lib.field_docs(cls)
    for field in dataclasses.fields(cls):
        if field.name in _SPECIAL or field.name in ("env", "her"):
            continue
        default = field.default
        kind = {bool: _bool, int: int, float: _finite_float, str: str}[type(default)]
        group.add_argument(
            _flag(field.name),
            type=kind,
            default=None,
            metavar=type(default).__name__.upper(),
            help=f"{docs.get(field.name, '')} (default: {default})",
        )


def _env_override(text: str):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"env settings are NAME=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    if isinstance(parsed, list):
        parsed = config_lib.tuplify(parsed)
    return key.strip(), parsed


def _add_design_flags(parser) -> None:
    parser.add_argument(
        "--run",
        required=True,
        help="a run directory of aac-jax train, or one env's folder of a sweep (runs/<sweep>/<env>)",
    )
    parser.add_argument("--cell", type=int, default=0, help="which trained actor: index of the seed or sweep cell")
    parser.add_argument("--dims", default=None, metavar="I,J", help="goal dimensions the verdict covers (default all)")
    parser.add_argument(
        "--min-r2",
        type=_finite_float,
        default=0.5,
        help="below this R^2 of any judged dimension, no verdict is given (default 0.5)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the probing rollouts")


def _dims_arg(text):
    if text is None:
        return None
    try:
        return [int(d) for d in text.split(",")]
    except ValueError:
        raise ValueError(f"--dims must be integers like 0,1, got {text!r}") from None


def _add_cache_flags(parser) -> None:
    from aac_jax.xla import compile_cache

    parser.add_argument(
        "--compile-cache",
        default=None,
        metavar="DIR",
        help=f"persistent compilation cache (default {compile_cache.default_dir()})",
    )
    parser.add_argument("--no-compile-cache", action="store_true", help="compile everything afresh, and cache nothing")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="aac-jax", description="Adviser-Actor-Critic in JAX.")
    sub = parser.add_subparsers(dest="command", required=True)

    train = sub.add_parser(
        "train",
        help="train and evaluate; writes a run directory",
        description="Train SAC/SAC+HER with a PID training adviser on an env, vmapped over "
        "seeds, and evaluate every evaluation adviser on the same weights.",
    )
    train.add_argument("--env", default="mass_spring_damper", help="env name (see `aac-jax envs`)")
    train.add_argument(
        "--env-set",
        type=_env_override,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override an env constant, e.g. --env-set max_steps=500 (repeatable)",
    )
    train.add_argument("--her", default="future", help=f"HER strategy: {', '.join(config_lib.HER_STRATEGIES)}")
    train.add_argument(
        "--train-adviser",
        type=_gains,
        default=None,
        metavar="KP,KI,KD[,T]",
        help="PID gains of the behaviour policy's adviser (default 1,0,0 = none)",
    )
    train.add_argument(
        "--eval-adviser",
        type=_gains,
        action="append",
        default=None,
        metavar="KP,KI,KD[,T]",
        help="an evaluation adviser (repeatable; default: 1,0,0 and 1.3,0.1,0.1)",
    )
    train.add_argument(
        "--her-relabel-prob", type=_finite_float, default=None, help="fraction of relabelled samples (default k/(k+1))"
    )
    train.add_argument("--hidden-sizes", default=None, metavar="W,W", help="hidden layer widths (default 128,128)")
    train.add_argument("--seeds", type=_positive_int, default=1, help="number of seeds trained together")
    train.add_argument("--seed", type=int, default=1, help="first seed number (seeds are seed..seed+N-1)")
    train.add_argument("--out", default=None, help="run directory to write (default: runs/<env>-<her>)")
    train.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    train.add_argument("--config", default=None, help="start from a config.json of an earlier run")
    train.add_argument(
        "--devices",
        default=None,
        metavar="all|N",
        help="split the seeds/cells over all or N devices (of every host); default: one device, unsharded",
    )
    train.add_argument(
        "--stability-model",
        default=None,
        metavar="STABILITY_JSON",
        help="warn when an evaluation adviser is unstable under this model (from aac-jax stability)",
    )
    _add_cache_flags(train)
    _add_dataclass_flags(train, config_lib.TrainConfig, "training settings (static)")
    _add_dataclass_flags(train, config_lib.Hyperparameters, "hyperparameters (traced)")

    render = sub.add_parser(
        "render",
        help="write a GIF/MP4 of an evaluation rollout",
        description="Roll out a trained policy (or a random one) on a fixed evaluation "
        "episode and write a video; says which renderer was used.",
    )
    render.add_argument("--checkpoint", default=None, help="a run directory written by `aac-jax train`")
    render.add_argument("--env", default=None, help="env name (default: the run's; required without --checkpoint)")
    render.add_argument("--seed-index", type=int, default=0, help="which of the run's seeds to show")
    render.add_argument("--episode", type=int, default=0, help="index in the env's fixed evaluation set")
    render.add_argument(
        "--eval-adviser",
        type=_gains,
        default=None,
        metavar="KP,KI,KD[,T]",
        help="adviser in front of the policy (default none)",
    )
    render.add_argument("--steps", type=_positive_int, default=None, help="rollout length (default min(300, limit))")
    render.add_argument("--backend", choices=("auto", "mujoco", "matplotlib"), default="auto")
    _add_cache_flags(render)
    render.add_argument("--out", required=True, help="output .gif or .mp4")

    sweep = sub.add_parser(
        "sweep",
        help="run a sweep spec (experiments/<name>.toml): every cell of an env in one program",
        description="Run every (HER, training adviser, seed) cell of a sweep spec, one vmapped "
        "program per env, evaluating every evaluation adviser on the same weights. "
        "Writes runs/<name>/ with RESULTS.md, results.json, curves.png and per-env "
        "checkpoints and metrics.",
    )
    sweep.add_argument("spec", help="spec file, e.g. experiments/paper (or experiments/paper.toml)")
    sweep.add_argument("--out", default=None, help="output directory (default runs/<spec name>)")
    sweep.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    sweep.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted sweep from its last progress checkpoint (same spec)",
    )
    sweep.add_argument(
        "--checkpoint-every",
        type=_positive_int,
        default=10,
        metavar="EPISODES",
        help="episodes between progress checkpoints of the env in flight (default 10)",
    )
    sweep.add_argument(
        "--devices",
        default=None,
        metavar="all|N",
        help="split the seeds/cells over all or N devices (of every host); default: one device, unsharded",
    )
    _add_cache_flags(sweep)
    sweep.add_argument(
        "--stability-model",
        default=None,
        metavar="STABILITY_JSON",
        help="warn when an evaluation adviser is unstable under this model (from aac-jax stability)",
    )

    ev = sub.add_parser(
        "eval",
        help="evaluate saved weights with any advisers, without training",
        description="Evaluate the final weights of a train run or of every cell of a sweep "
        "(runs/<sweep>) on the env's fixed evaluation episodes, under each --eval-adviser.",
    )
    ev.add_argument("--run", required=True, help="a run directory of aac-jax train or aac-jax sweep")
    ev.add_argument(
        "--eval-adviser",
        action="append",
        type=_gains,
        required=True,
        metavar="KP,KI,KD[,T]",
        help="an adviser to evaluate (repeat the flag for several)",
    )
    _add_cache_flags(ev)
    ev.add_argument("--json", default=None, help="also write the rows to this JSON file")

    stab = sub.add_parser(
        "stability",
        help="identify a trained actor's error model and its stable adviser gains",
        description="Roll out one trained actor with small probing shifts of the synthetic "
        "error, fit the paper's second-order error model per goal dimension "
        "(a0, a1, B, a constant disturbance) by least squares, and print it with "
        "the Routh-Hurwitz stable region. Saves <run>/stability.json, which "
        "aac-jax eval (and train/sweep --stability-model) warn from.",
    )
    _add_design_flags(stab)
    stab.add_argument("--episodes", type=_positive_int, default=16, help="probing rollouts (default 16)")
    stab.add_argument("--steps", type=_positive_int, default=300, help="steps per probing rollout (default 300)")
    stab.add_argument(
        "--amplitude",
        type=_finite_float,
        default=0.3,
        help="probe amplitude added to the synthetic error (default 0.3)",
    )
    stab.add_argument("--hold", type=_positive_int, default=5, help="steps each probe level is held (default 5)")
    stab.add_argument("--skip", type=int, default=60, help="initial transient steps left out of the fit (default 60)")
    _add_cache_flags(stab)
    stab.add_argument("--json", default=None, help="also write the model and verdicts to this JSON file")

    tune = sub.add_parser(
        "tune",
        help="search PID adviser gains on a trained actor (one jitted, vmapped program)",
        description="Evaluate every (Kp, Ki, Kd) of a grid on a trained actor's weights, with "
        "the steady-state error, ITAE, overshoot and the Routh-Hurwitz verdict under "
        "the run's identified error model (identified first if needed); print the "
        "best stable gains and write a heatmap over (Kp, Ki) at the best Kd.",
    )
    _add_design_flags(tune)
    tune.add_argument(
        "--kp",
        default="0.5:3:0.25",
        help="Kp values: start:stop:step or one number "
        "(--dims defaults to the dimensions judged by aac-jax stability for this cell)",
    )
    tune.add_argument("--ki", default="0:0.5:0.05", help="Ki values")
    tune.add_argument("--kd", default="0:0.5:0.05", help="Kd values")
    tune.add_argument("--T", type=_finite_float, default=0.1, help="derivative filter constant (default 0.1)")
    tune.add_argument(
        "--horizon", type=_positive_int, default=None, help="rollout steps (default: the run's eval horizon)"
    )
    tune.add_argument("--top", type=_positive_int, default=5, help="rows of the printed ranking (default 5)")
    tune.add_argument("--out", default=None, help="heatmap PNG (default <run>/tune_heatmap.png)")
    tune.add_argument("--json", default=None, help="also write every gain set's metrics to this JSON file")
    _add_cache_flags(tune)
    tune.add_argument(
        "--devices",
        default=None,
        metavar="all|N",
        help="split the gain sets over all or N devices; default: one device, unsharded",
    )

    from aac_jax.deploy import commands as deploy_commands

    deploy_commands.add_parsers(sub, _gains, _positive_float)

    envs = sub.add_parser("envs", help="list environments and their spaces")
    envs.add_argument("--json", action="store_true", help="print JSON")
    return parser


def config_from_args(args) -> config_lib.TrainConfig:
    if args.config:
        from aac_jax.run import checkpoint

        base = (
            checkpoint.load_config(os.path.dirname(os.path.abspath(args.config)))
            if os.path.basename(args.config) == checkpoint.CONFIG_FILE
            else checkpoint.load_config(args.config)
        )
    else:
        base = config_lib.TrainConfig()
    hyper_updates = {}
    for field in dataclasses.fields(config_lib.Hyperparameters):
        value = getattr(args, field.name, None)
        if value is not None and field.name not in ("train_adviser", "eval_advisers"):
            hyper_updates[field.name] = value
    if args.train_adviser is not None:
        hyper_updates["train_adviser"] = args.train_adviser
    if args.eval_adviser:
        hyper_updates["eval_advisers"] = tuple(args.eval_adviser)
    updates = {"env": args.env, "her": args.her}
    for field in dataclasses.fields(config_lib.TrainConfig):
        if field.name in _SPECIAL or field.name in ("env", "her"):
            continue
        value = getattr(args, field.name, None)
        if value is not None:
            updates[field.name] = value
    if args.hidden_sizes:
        try:
            updates["hidden_sizes"] = tuple(int(w) for w in args.hidden_sizes.split(","))
        except ValueError:
            raise ValueError(f"--hidden-sizes must be integers like 128,128, got {args.hidden_sizes!r}") from None
    if args.env_set:
        updates["env_overrides"] = tuple(args.env_set)
    hyper = dataclasses.replace(base.hyper, **hyper_updates)
    return dataclasses.replace(base, hyper=hyper, **updates)


def cmd_train(args) -> int:
    from aac_jax.run import driver as runner
    from aac_jax.xla import sharding

    config = config_from_args(args)
    devices = sharding.parse_devices(args.devices)
    _warn_unstable(args.stability_model, config.hyper.eval_advisers)
    seeds = list(range(args.seed, args.seed + args.seeds))
    out = args.out or os.path.join("runs", f"{config.env}-{config.her}")
    command = "aac-jax " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    result = runner.run(
        config,
        seeds,
        out,
        overwrite=args.overwrite,
        show_progress=not args.no_progress,
        command=command,
        devices=devices,
    )
    print(
        f"\n{config.env}, HER={config.her}, training adviser "
        f"{Gains.of(config.hyper.train_adviser).label}, "
        f"{len(seeds)} seeds, final evaluation ({result.wall_time:.0f} s, {result.compile_time:.0f} s of it compiling):"
    )
    print(result.table)
    print(f"\nwrote {result.out_dir}" if result.out_dir else f"\n{_not_the_writer()}")
    return 0


def _not_the_writer() -> str:
    import jax

    return f"process {jax.process_index()} of {jax.process_count()}: process 0 writes the outputs"


def cmd_sweep(args) -> int:
    from aac_jax.run.sweep import run as sweep_run
    from aac_jax.run.sweep import spec as sweep
    from aac_jax.xla import sharding

    spec = sweep.load_spec(args.spec)
    devices = sharding.parse_devices(args.devices)
    _warn_unstable(args.stability_model, spec.eval_advisers)
    out = args.out or os.path.join("runs", spec.name)
    command = "aac-jax " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    meta = sweep_run.run_sweep(
        spec,
        out,
        overwrite=args.overwrite,
        show_progress=not args.no_progress,
        command=command,
        resume=args.resume,
        checkpoint_every=args.checkpoint_every,
        devices=devices,
    )
    if not sharding.is_writer():
        print(_not_the_writer())
        return 0
    with open(os.path.join(out, "RESULTS.md")) as f:
        print(f.read())
    print(f"wrote {os.path.abspath(out)} ({meta['wall_time_s']:.0f} s)")
    return 0


def cmd_eval(args) -> int:
    from aac_jax.run import reevaluate

    rows = []
    for run_dir in reevaluate.run_dirs(args.run):
        model_path = os.path.join(run_dir, "stability.json")
        if os.path.isfile(model_path):
            _warn_unstable(model_path, args.eval_adviser)
        rows += reevaluate.evaluate_dir(run_dir, args.eval_adviser)
    print(reevaluate.format_rows(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)
        print(f"wrote {args.json}")
    return 0


def _warn_unstable(model_path, gains) -> None:
    """Print a warning for each adviser the model predicts unstable; changes nothing."""
    if not model_path:
        return
    from aac_jax.design import stability

    if not os.path.isfile(model_path):
        raise ValueError(f"stability model {model_path!r} does not exist (write one with aac-jax stability)")
    model = stability.load_model(model_path)
    with open(model_path) as f:
        saved = json.load(f)
    for line in stability.unstable_warnings(
        model, [tuple(g) for g in gains], saved.get("min_r2", 0.5), saved.get("dims")
    ):
        print(f"{line} (model: {model_path})", file=sys.stderr)


def cmd_stability(args) -> int:
    from aac_jax.core.gains import PAPER_EVAL
    from aac_jax.design import stability, tune
    from aac_jax.run import saved

    if not 0 <= args.skip <= args.steps - 3:
        raise ValueError(f"--skip must be in [0, --steps - 3 = {args.steps - 3}], got {args.skip}")
    program, run, _, model, dims = saved.identify_run(
        args.run,
        args.cell,
        args.seed,
        args.episodes,
        args.steps,
        args.amplitude,
        args.hold,
        args.skip,
        _dims_arg(args.dims),
        args.min_r2,
    )
    path = os.path.join(args.run, stability.MODEL_FILE)
    print(f"{program.config.env}, run {args.cell} ({run}): identified error model e'' = a0 e + a1 e' + B eps + d\n")
    print(tune.format_model(model, dims, args.min_r2))
    print("\nstable region (Routh-Hurwitz, per dimension, b = B_ii):")
    print("\n".join("  " + line for line in stability.stable_region(model)))
    gains = list(program.config.hyper.eval_advisers)
    if PAPER_EVAL not in gains:
        gains.append(PAPER_EVAL)
    print(f"\nverdicts (dims {','.join(map(str, dims))}):")
    print("\n".join("  " + line for line in tune.verdict_lines(model, gains, dims, args.min_r2)))
    print(f"\nwrote {path}")
    if args.json:
        verdicts = {g.label: str(stability.model_verdict(model, *g[:3], args.min_r2, dims)[0]) for g in gains}
        _write_json(
            args.json,
            {
                "model": model.to_dict(),
                "dims": dims,
                "verdicts": verdicts,
                "tracking_rho": stability.command_tracking(model.tracking_gain())[0],
            },
        )
    return 0


def cmd_tune(args) -> int:
    from aac_jax.core.gains import PAPER_EVAL
    from aac_jax.design import stability, tune
    from aac_jax.run import saved
    from aac_jax.xla import sharding

    devices = sharding.parse_devices(args.devices)
    kp, ki, kd = (stability.parse_range(getattr(args, n), n) for n in ("kp", "ki", "kd"))
    if not args.T > 0:
        raise ValueError(f"--T must be > 0, got {args.T}")
    out = args.out or os.path.join(args.run, "tune_heatmap.png")
    if not out.endswith(".png"):
        raise ValueError(f"--out must be a .png file, got {out!r}")
    dims_arg = _dims_arg(args.dims)
    result, model, size, program, dims = saved.tune_run(
        args.run, kp, ki, kd, args.T, args.cell, dims_arg, args.min_r2, args.horizon, seed=args.seed, devices=devices
    )
    best = result.best()
    print(
        f"{program.config.env}, run {args.cell}: {size} gain sets (+ the paper's {PAPER_EVAL.label}) "
        f"on {program.env.num_eval_episodes} evaluation episodes, T = {args.T:g}\n"
    )
    print(tune.format_search(result, size, args.top))
    print("\n" + tune.agreement(result, size))
    print(
        f"\nbest {'stable ' if result.verdict[best] == stability.STABLE else ''}gains: "
        f"Kp={result.kp[best]:.4g} Ki={result.ki[best]:.4g} Kd={result.kd[best]:.4g} "
        f"(steady-state error {result.metrics['steady_state_error'][best]:.4g}, against "
        f"{result.metrics['steady_state_error'][-1]:.4g} for the paper's {PAPER_EVAL.label})"
    )
    tune.heatmap(out, result, size, kp, ki, kd, model, dims, args.min_r2)
    print(f"wrote {out}")
    if args.json:
        _write_json(
            args.json,
            {
                "kp": result.kp.tolist(),
                "ki": result.ki.tolist(),
                "kd": result.kd.tolist(),
                "T": result.T,
                "verdict": result.verdict.tolist(),
                "best": best,
                "metrics": {k: v.tolist() for k, v in result.metrics.items()},
            },
        )
    return 0


def _write_json(path: str, payload: dict) -> None:
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(payload, f, indent=2)
    os.replace(tmp, path)
    print(f"wrote {path}")


def cmd_render(args) -> int:
    import jax

    from aac_jax import envs
    from aac_jax.core.sac import networks as nets
    from aac_jax.design import render
    from aac_jax.run import checkpoint

    if args.checkpoint:
        program, seeds, sac = checkpoint.load_run(args.checkpoint)
        if args.env and args.env != program.config.env:
            raise ValueError(f"--env {args.env!r} does not match the run's env {program.config.env!r}")
        if not 0 <= args.seed_index < len(seeds):
            raise ValueError(f"--seed-index must be in [0, {len(seeds)}), got {args.seed_index}")
        env = program.env
        params = jax.tree.map(lambda leaf: leaf[args.seed_index], sac.actor_params)
        policy = lambda x, key: nets.deterministic_action(program.networks, params, x)  # noqa: E731
        what = f"seed {seeds[args.seed_index]} of {args.checkpoint}"
    elif args.env:
        env = envs.make(args.env)
        policy = lambda x, key: jax.random.uniform(key, (env.action_size,), minval=-1, maxval=1)  # noqa: E731
        what = "a random policy"
    else:
        raise ValueError("render needs --checkpoint RUN_DIR or --env NAME")
    pid = adviser_lib.PID(*args.eval_adviser) if args.eval_adviser else None
    used = render.render(
        env, policy, args.out, adviser=pid, episode=args.episode, steps=args.steps, backend=args.backend
    )
    print(f"wrote {args.out}: {env.name}, {what}, evaluation episode {args.episode}, rendered with {used}")
    return 0


def cmd_envs(args) -> int:
    from aac_jax import envs

    listing = {name: dict(envs.make(name).spaces(), variants=list(envs.variants(name))) for name in envs.names()}
    if args.json:
        print(json.dumps(listing, indent=2))
        return 0
    for name, spaces in listing.items():
        print(
            f"{name}: observation {spaces['observation']}, goal {spaces['goal']}, action {spaces['action']} "
            f"in [-1, 1], dt {spaces['dt']} s, {spaces['max_steps']} steps, "
            f"{spaces['eval_episodes']} evaluation episodes; variants: {', '.join(spaces['variants'])}"
        )
    return 0


def main(argv=None) -> int:
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()  # before JAX starts its CPU backend (README, "Notes on the CPU backend")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "render":  # MuJoCo reads MUJOCO_GL once, when it is first imported
        os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        from aac_jax.xla import sharding

        if hasattr(args, "compile_cache") and not args.no_compile_cache:
            from aac_jax.xla import compile_cache

            compile_cache.enable(args.compile_cache)
        sharding.initialize_distributed()  # several hosts, when the coordinator variables say so
        if args.command == "train":
            return cmd_train(args)
        if args.command == "eval":
            return cmd_eval(args)
        if args.command == "sweep":
            return cmd_sweep(args)
        if args.command == "envs":
            return cmd_envs(args)
        if args.command == "render":
            return cmd_render(args)
        if args.command == "stability":
            return cmd_stability(args)
        if args.command == "tune":
            return cmd_tune(args)
        if args.command in ("fly", "sim-vehicle"):
            from aac_jax.deploy import commands as deploy_commands

            return (deploy_commands.cmd_fly if args.command == "fly" else deploy_commands.cmd_sim_vehicle)(args)
    except ValueError as err:  # bad input: one clear line, nothing written; anything else is a bug: traceback, exit 1
        print(f"aac-jax: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("aac-jax: interrupted; no output written", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
