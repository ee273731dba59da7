"""The private APIs of JAX and tyro that aac-jax relies on, in this one module.

Neither library offers these publicly at the pinned versions (jax 0.10, tyro 1.0):

* whether JAX has started its backends (``jax._src.xla_bridge.backends_are_initialized``): the
  CPU set-up (:mod:`aac_jax.xla.cpu_backend`) can size XLA:CPU's thread pool only before then;
* tyro's structured parse-error events (``tyro._errors``): a command line tyro rejects
  becomes one line of ours instead of tyro's box (:mod:`aac_jax.cli`).

``tests/test_adapters.py`` pins the behaviour used here, so an upgrade that changes it fails
there, in one place, rather than somewhere downstream.
"""

from __future__ import annotations

import contextlib


def backends_started() -> bool:
    """Whether JAX has started its backends in this process (after which their settings are fixed)."""
    from jax._src import xla_bridge

    return bool(xla_bridge.backends_are_initialized())


@contextlib.contextmanager
def on_parse_error(callback):
    """Within the block, tyro calls ``callback(event)`` on a rejected command line (before printing)."""
    from tyro import _errors as events

    with events.on_parse_error(callback):
        yield


def _flag(argument) -> str:
    names = getattr(getattr(argument, "lowered", None), "name_or_flags", None) or ()
    return names[0] if names else "the command line"


def parse_error_line(event) -> str:
    """One line for a rejected command line, from tyro's parse-error event (its hook is
    experimental, so an event of a kind not known here gets a general line)."""
    from tyro import _errors as events

    if isinstance(event, events.InstantiationFailure):  # our value parsers' BadInput, with its flag
        message = event.message
        if "no type matching" in message and "]: " in message:  # an Optional flag: the value's own error
            message = message.rsplit("]: ", 1)[1]
        return f"{_flag(event.argument)}: {message}" if event.argument is not None else message
    if isinstance(event, events.BadValue):
        given = f" {event.offending_value!r}" if event.offending_value is not None else ""
        return f"{_flag(event.argument)}{given}: {event.reason.replace('_', ' ')}"
    if isinstance(event, events.InvalidChoice):
        return f"{_flag(event.argument)}: {event.value!r} is not one of {', '.join(event.choices)}"
    if isinstance(event, events.UnrecognizedArgs):
        return f"unrecognized arguments: {' '.join(event.tokens)}"
    if isinstance(event, events.MissingArgs):
        return "missing " + ", ".join(_flag(getattr(a, "arg", None)) for a in event.missing_arguments)
    if isinstance(event, events.MutexConflict):
        return f"{event.first_token} and {event.second_token} cannot be given together"
    return f"the command line was rejected ({type(event).__name__})"
