"""The ``aac-jax`` command line: parse, configure the process, dispatch.

Commands (aac-jax COMMAND --help documents every flag):
  train        train an agent (SAC, TD3, DDPG; +HER) with a training adviser, evaluate every evaluation adviser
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
:mod:`aac_jax.run.saved`, :mod:`aac_jax.outside.commands`, :mod:`aac_jax.deploy.commands`) and, for ``train``, from ``TrainConfig`` and
``Hyperparameters`` with their field docstrings as the help.  tyro was chosen because it
is the JAX RL field's convention for exactly this (typed flags from frozen config
dataclasses and their docstrings), and it is kept up to date.

Bad input (:class:`aac_jax.errors.BadInput`, raised by our own validation) ends with one line
on stderr, exit status 2, and no output directory.  A command line tyro rejects (an unknown
flag, a missing value, a value our parsers refuse) reaches us as tyro's structured parse-error
event, which becomes that one line; no text of tyro's is parsed.  ``train --config FILE`` is
read by tyro first, and sets the defaults the other flags override.  Any other error, a ValueError of JAX's or
NumPy's included, is a bug: its traceback is printed and the exit status is 1.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
import threading
from typing import Annotated, Optional

from aac_jax.errors import BadInput

PROG = "aac-jax"


def subprocess_argv(*args: str) -> list:
    """The argv that runs ``aac-jax ARGS`` in a new process of this interpreter."""
    return [sys.executable, "-m", "aac_jax.cli", *args]


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split())


COMMANDS = {
    "train": "aac_jax.run.commands:Train",
    "sweep": "aac_jax.run.commands:Sweep",
    "eval": "aac_jax.run.commands:Eval",
    "stability": "aac_jax.run.saved:Stability",
    "tune": "aac_jax.run.saved:Tune",
    "eval-policy": "aac_jax.outside.commands:EvalPolicy",
    "tune-policy": "aac_jax.outside.commands:TunePolicy",
    "render": "aac_jax.run.saved:Render",
    "fly": "aac_jax.deploy.commands:Fly",
    "sim-vehicle": "aac_jax.deploy.commands:SimVehicle",
    "envs": "aac_jax.run.commands:Envs",
}
"""Command name -> ``module:Class`` of its dataclass, in the order ``--help`` lists them. A command's
module is imported only when it is asked for, so the training commands never import the products
around the method (outside policies, MAVLink deployment)."""


def command(name: str) -> type:
    """The dataclass of the command ``name``, its module imported; BadInput, in one line, where that
    module cannot be imported here (a product whose dependencies are not installed)."""
    import importlib

    module, _, cls = COMMANDS[name].partition(":")
    try:
        return getattr(importlib.import_module(module), cls)
    except ImportError as err:
        raise BadInput(f"{name} needs {module}, which cannot be imported here ({_one_line(err)})") from None


def commands() -> dict:
    """Command name -> its dataclass, in the order ``--help`` lists them: every command whose module
    imports here."""
    table = {}
    for name in COMMANDS:
        try:
            table[name] = command(name)
        except BadInput:
            continue
    return table


class _Refused(Exception):
    """A command line tyro rejected, as one line (raised by :func:`_refusal` to take over tyro's report)."""


def _refusal(event) -> None:
    from aac_jax import adapters

    raise _Refused(adapters.parse_error_line(event))


def _tyro_cli(cls, prog: str, args: list, **kwargs):
    """``tyro.cli`` with bad input ending as :class:`_Refused` (one line) rather than tyro's box."""
    import tyro

    from aac_jax import adapters

    with adapters.on_parse_error(_refusal):
        return tyro.cli(cls, prog=prog, args=args, config=(tyro.conf.FlagCreatePairsOff,), **kwargs)


def load_plugins(argv: list) -> list:
    """Import the plug-ins the ``AAC_JAX_PLUGINS`` variable and every ``--plugin`` of ``argv`` name,
    before the command line is parsed (their registrations decide what its flags accept)."""
    from aac_jax import plugins
    from aac_jax.run import flags

    named = plugins.load(plugins.from_environment(os.environ), f"(from {plugins.ENV_VAR})")
    return named + plugins.load(flags.plugin_args(argv), "(from --plugin)")


def _config_file_flag() -> type:
    """What ``train`` reads first: the ``--config`` whose run sets the defaults of every other flag."""
    import tyro

    field = ("config_file", Annotated[Optional[str], tyro.conf.arg(name="config")], dataclasses.field(default=None))
    return dataclasses.make_dataclass("ConfigFile", [field], frozen=True)


def _plugins_after_command(argv: list) -> list:
    """``--plugin X`` given before the command (a global flag's usual place) moved after it, where
    every command takes it: ``aac-jax --plugin X train ...`` is ``aac-jax train --plugin X ...``."""
    leading, i = [], 0
    while i < len(argv) and (argv[i] == "--plugin" or argv[i].startswith("--plugin=")):
        step = 1 if argv[i].startswith("--plugin=") else 2
        leading += argv[i : i + step]
        i += step
    if not leading or i >= len(argv):
        return argv
    return [argv[i], *leading, *argv[i + 1 :]]


def parse(argv: list) -> object:
    """The command dataclass instance for ``argv``; bad input raises ``SystemExit(2)`` after one line."""
    from aac_jax.run import flags

    argv = _plugins_after_command(argv)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        if argv and argv[0] not in ("-h", "--help"):
            print(f"{PROG}: error: unknown command {argv[0]!r}; choose from {', '.join(COMMANDS)}", file=sys.stderr)
            raise SystemExit(2)
        print(f"usage: {PROG} COMMAND [FLAGS]   ({PROG} COMMAND --help for its flags)\n")
        print((__doc__ or "").split("\n\n")[1])
        raise SystemExit(0 if argv else 2)
    name, rest = argv[0], list(argv[1:])
    prog = f"{PROG} {name}"
    try:
        load_plugins(rest)
        default = _train_default(prog, rest) if name == "train" else None
        extra = {} if default is None else {"default": default}
        about = flags.HelpFor(
            algo=flags.prescan(rest, "--algo") or (default.config.algo if default else "sac"),
            env=flags.prescan(rest, "--env") or (default.config.env if default else "mass_spring_damper"),
        )
        return _tyro_cli(command(name), prog, rest, registry=flags.config_registry(about), **extra)
    except (_Refused, BadInput) as err:
        print(f"{prog}: error: {_one_line(err)}", file=sys.stderr)
        raise SystemExit(2) from None


def parse_script(cls, argv=None, description: Optional[str] = None, prog: Optional[str] = None):
    """The command line of an experiment script (``experiments/*.py``), by the CLI's convention: a
    frozen dataclass ``cls`` whose fields and their docstrings are the flags and their help, parsed
    by tyro; bad input ends in one line and exit status 2, as for ``aac-jax``."""
    prog = prog or os.path.basename(sys.argv[0])
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        load_plugins(argv)
        return _tyro_cli(cls, prog, argv, description=description)
    except (_Refused, BadInput) as err:
        print(f"{prog}: error: {_one_line(err)}", file=sys.stderr)
        raise SystemExit(2) from None


def script_error(message: str, prog: Optional[str] = None):
    """End an experiment script on bad input as :func:`parse_script` does: one line, exit status 2."""
    print(f"{prog or os.path.basename(sys.argv[0])}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _train_default(prog: str, rest: list):
    """``--config FILE`` (read by tyro first, the other flags left for the second pass) sets the
    defaults that the other train flags override."""
    from aac_jax.run import commands as run

    if any(a in ("-h", "--help") for a in rest):
        return run.Train()
    first, _ = _tyro_cli(_config_file_flag(), prog, rest, return_unknown_args=True, add_help=False)
    if first.config_file is None:
        return run.Train()
    return run.Train(config=run.base_config(first.config_file), config_file=first.config_file)


def main(argv=None) -> int:
    from aac_jax.xla import cpu_backend

    try:
        cpu_backend.configure()  # aac_jax.configure_cpu(): the CLI is an entry point (docs/cpu-backend.md)
    except BadInput as err:  # AAC_JAX_CPU_ISA not a setting
        print(f"{PROG}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    argv = _plugins_after_command(list(sys.argv[1:] if argv is None else argv))
    try:
        command = parse(argv)
    except SystemExit as done:
        return int(done.code or 0)
    if argv[0] == "render":  # MuJoCo reads MUJOCO_GL once, when it is first imported
        os.environ.setdefault("MUJOCO_GL", "egl")
    termination = _Termination()
    previous = termination.install()
    try:
        from aac_jax.xla import sharding

        if hasattr(command, "enable_cache"):
            command.enable_cache()
        sharding.initialize_distributed()  # several hosts, when the coordinator variables say so
        code = int(command.run())
        termination.taken()
        return code
    except BadInput as err:  # bad input: one clear line, nothing written; anything else is a bug: traceback, exit 1
        print(f"{PROG}: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except Exception as err:
        if not (termination.pending or _raised_by_interrupt(err)):
            raise
        return _interrupted(command, termination)
    except KeyboardInterrupt:
        return _interrupted(command, termination)
    finally:
        termination.taken()
        if previous is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, previous)


def _interrupted(command, termination) -> int:
    termination.taken()
    what = command.interrupted() if hasattr(command, "interrupted") else "no output written"
    print(f"{PROG}: interrupted; {what}", file=sys.stderr)
    return 130


def _raised_by_interrupt(err: BaseException) -> bool:
    """Whether a KeyboardInterrupt is in ``err``'s chain. Ctrl-C or SIGTERM can land inside a
    Python function that C code called (NumPy's dtype hook did, in CI); C then reports a
    SystemError whose cause is the interrupt, and the interrupt must still win."""
    seen = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, KeyboardInterrupt):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


class _Termination:
    """SIGTERM ends a command as Ctrl-C does (partial outputs removed, or kept to resume, and a
    line saying which), not silently with a stale partial folder. Commands that handle it
    themselves (fly, sim-vehicle) install their own while they run.

    The KeyboardInterrupt it raises is lost where Python ignores exceptions (a garbage-collection
    callback, as XLA registers, or a ``__del__``): the signal is then sent again every second until
    the command has taken it (``taken``)."""

    RESEND_S = 1.0

    def __init__(self):
        self.pending = False
        self.resender: Optional[threading.Thread] = None

    def install(self):
        """Handle SIGTERM from now on (main thread only); returns the previous handler."""
        if threading.current_thread() is not threading.main_thread():
            return signal.getsignal(signal.SIGTERM)
        return signal.signal(signal.SIGTERM, self.interrupt)

    def interrupt(self, signum, frame):
        self.pending = True
        if self.resender is None:
            self.resender = threading.Thread(target=self._resend, daemon=True)
            self.resender.start()
        raise KeyboardInterrupt

    def _resend(self):
        import time

        while True:
            time.sleep(self.RESEND_S)
            if not self.pending:
                return
            os.kill(os.getpid(), signal.SIGTERM)

    def taken(self):
        """The command ended or has the interrupt in hand: no more resending."""
        self.pending = False


if __name__ == "__main__":
    sys.exit(main())
