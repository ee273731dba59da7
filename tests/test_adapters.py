"""The private JAX and tyro behaviour aac-jax relies on (aac_jax/adapters.py), pinned: if an upgrade
changes it, these fail here rather than somewhere downstream."""

import dataclasses
import subprocess
import sys
from typing import Literal

import pytest
import tyro

from aac_jax import adapters
from aac_jax.run.flags import PositiveInt


def test_backends_started_tells_before_from_after_the_first_jax_work():
    probe = (
        "import jax, jax.numpy as jnp\n"
        "from aac_jax import adapters\n"
        "before = adapters.backends_started()\n"
        "jax.block_until_ready(jnp.ones(2) + 1)\n"
        "print(before, adapters.backends_started())\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["False", "True"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Flags:
    count: PositiveInt = 1
    """A positive count (our own value parser, which raises BadInput)."""
    mode: Literal["a", "b"] = "a"
    """A choice."""
    name: str
    """A required name."""


def _line(args) -> str:
    events = []

    def keep(event):
        events.append(adapters.parse_error_line(event))
        raise RuntimeError("refused")

    with adapters.on_parse_error(keep), pytest.raises(RuntimeError, match="refused"):
        tyro.cli(Flags, args=args)
    return events[0]


@pytest.mark.parametrize(
    "args, line",
    [
        (["--name", "x", "--colour", "red"], "unrecognized arguments: --colour red"),
        (["--name", "x", "--mode", "c"], "--mode: 'c' is not one of a, b"),
        (["--count", "2"], "missing --name"),
        (["--name", "x", "--count", "0"], "--count: must be >= 1, got 0"),
    ],
)
def test_a_rejected_command_line_reaches_us_as_one_event(args, line):
    assert _line(args) == line
