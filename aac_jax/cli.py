"""The ``aac-jax`` command line: parse, configure the process, dispatch.

Commands (aac-jax COMMAND --help documents every flag):
  train        train SAC / SAC+HER with a training adviser, evaluate every evaluation adviser
  sweep        run a sweep spec (experiments/<name>.toml): every cell of an env in one program
  eval         evaluate saved weights with any advisers, without training
  stability    identify a trained actor's error model and its stable adviser gains
  tune         search PID adviser gains on a trained actor (one jitted, vmapped program)
  eval-policy  advisers in front of an outside policy (.pt, SB3 zip, run) on a Gymnasium goal env
  tune-policy  choose an adviser for an outside policy on tuning episodes, quote it on held-out ones
  render       write a GIF/MP4 of an evaluation rollout (MuJoCo offscreen, or matplotlib)
  fly          fly a trained quadcopter policy over MAVLink (PX4 OFFBOARD)
  sim-vehicle  a PX4-like vehicle on MAVLink to fly against
  envs         list the registered environments and their spaces

The flags are built by tyro from the command dataclasses (:mod:`aac_jax.run.commands`,
:mod:`aac_jax.deploy.commands`) and, for ``train``, from ``TrainConfig`` and
``Hyperparameters`` with their field docstrings as the help.  tyro was chosen because it
is the JAX RL field's convention for exactly this (typed flags from frozen config
dataclasses and their docstrings), and it is kept up to date.

Bad input (:class:`aac_jax.errors.BadInput`, raised by our own validation) ends with one line
on stderr, exit status 2, and no output directory.  Any other error, a ValueError of JAX's or
NumPy's included, is a bug: its traceback is printed and the exit status is 1.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys

from aac_jax.errors import BadInput

PROG = "aac-jax"


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


def commands() -> dict:
    """Command name -> its dataclass, in the order ``--help`` lists them."""
    from aac_jax.deploy import commands as deploy
    from aac_jax.run import commands as run
    from aac_jax.run import policy_commands

    return {
        "train": run.Train,
        "sweep": run.Sweep,
        "eval": run.Eval,
        "stability": run.Stability,
        "tune": run.Tune,
        "eval-policy": policy_commands.EvalPolicy,
        "tune-policy": policy_commands.TunePolicy,
        "render": run.Render,
        "fly": deploy.Fly,
        "sim-vehicle": deploy.SimVehicle,
        "envs": run.Envs,
    }


def one_line(report: str) -> str:
    """The message of tyro's boxed error report, on one line."""
    lines = [re.sub(r"^[\s│╭╮╰╯─|+-]*|[\s│╭╮╰╯─|+-]*$", "", line) for line in report.splitlines()]
    lines = [line for line in lines if line]
    if not lines:
        return "bad command line"
    # a title line, then the message up to the first separator or "Argument helptext"
    body = []
    for line in lines[1:]:
        if line.startswith(("Argument helptext", "For full helptext", "usage:")):
            break
        body.append(line)
    message = " ".join(body or lines).strip()
    # an optional flag's value fails as "no type matching {None}|T ...]: <our message>": keep ours
    optional = re.match(r"^(Error parsing [^:]+): no type matching .*\]: (.+)$", message)
    return f"{optional.group(1)}: {optional.group(2)}" if optional else message


def parse(argv: list) -> object:
    """The command dataclass instance for ``argv``; bad input raises ``SystemExit(2)`` after one line."""
    import tyro

    from aac_jax.run import flags

    table = commands()
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in table:
        if argv and argv[0] not in ("-h", "--help"):
            print(f"{PROG}: error: unknown command {argv[0]!r}; choose from {', '.join(table)}", file=sys.stderr)
            raise SystemExit(2)
        print(f"usage: {PROG} COMMAND [FLAGS]   ({PROG} COMMAND --help for its flags)\n")
        print((__doc__ or "").split("\n\n")[1])
        raise SystemExit(0 if argv else 2)
    name, rest = argv[0], list(argv[1:])
    cls = table[name]
    default = tyro.MISSING_NONPROP
    if name == "train":
        default = _train_default(rest)
    report = io.StringIO()
    columns = os.environ.get("COLUMNS")
    try:
        # a wide, captured error report, so its message comes out whole on one line
        if not any(a in ("-h", "--help") for a in rest):
            os.environ["COLUMNS"] = "100000"
        with contextlib.redirect_stderr(report):
            return tyro.cli(
                cls,
                prog=f"{PROG} {name}",
                args=rest,
                default=default,
                registry=flags.config_registry(),
                config=(tyro.conf.FlagCreatePairsOff,),
            )
    except SystemExit as done:
        if done.code not in (0, None):
            print(f"{PROG} {name}: error: {one_line(report.getvalue())}", file=sys.stderr)
            raise SystemExit(2) from None
        sys.stderr.write(report.getvalue())
        raise
    finally:
        if columns is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = columns


def _train_default(rest: list):
    """``--config FILE`` sets the defaults the other train flags override."""
    from aac_jax.run import commands as run

    path = None
    for i, arg in enumerate(rest):
        if arg == "--config" and i + 1 < len(rest):
            path = rest[i + 1]
        elif arg.startswith("--config="):
            path = arg.split("=", 1)[1]
    if path is None or any(a in ("-h", "--help") for a in rest):
        return run.Train()
    try:
        return run.Train(config=run.base_config(path), config_file=path)
    except BadInput as err:
        print(f"{PROG} train: error: {_one_line(err)}", file=sys.stderr)
        raise SystemExit(2) from None


def main(argv=None) -> int:
    from aac_jax.xla import cpu_backend

    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        command = parse(argv)
    except SystemExit as done:
        return int(done.code or 0)
    if argv[0] == "render":  # MuJoCo reads MUJOCO_GL once, when it is first imported
        os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        from aac_jax.xla import sharding

        if hasattr(command, "enable_cache"):
            command.enable_cache()
        sharding.initialize_distributed()  # several hosts, when the coordinator variables say so
        return int(command.run())
    except BadInput as err:  # bad input: one clear line, nothing written; anything else is a bug: traceback, exit 1
        print(f"{PROG}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted; no output written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
