"""A plug-in agent that breaks the trainer's contract is refused before anything compiles, in one
line naming it: a wrong action shape, a vector metric, a state that changes form in update; the
example plug-in agent, which keeps the contract, trains."""

import dataclasses

import jax.numpy as jnp
import pytest
from helpers import TINY_CLI, tiny_config

from aac_jax import agents, make_train
from aac_jax.errors import BadInput


def _example():
    import os
    import sys

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples", "plugin"))
    from aac_plugin_example.agent import FixedTemperatureSAC

    return FixedTemperatureSAC


@pytest.fixture(autouse=True)
def _forget_the_test_agents():
    """The agents registered here leave the registry after each test (others list every agent)."""
    before = set(agents.names())
    yield
    for name in set(agents.names()) - before:
        agents.unregister(name)


def _broken(name: str, **methods):
    cls = dataclasses.make_dataclass(name, [], bases=(_example(),), frozen=True, namespace=methods)
    cls.__module__ = "broken_plugin"
    agents.register(name, cls, replace=True)
    return name


def _wide_act(self, state, x, key):
    return jnp.zeros((self.action_size + 1,))


def _vector_metric(self, state, batch, key, hp):
    new, metrics = _example().update(self, state, batch, key, hp)
    return new, {**metrics, "per_sample": batch.reward}


def _state_grows(self, state, batch, key, hp):
    new, metrics = _example().update(self, state, batch, key, hp)
    return new.replace(actor_params={"extra": jnp.zeros(3), "old": new.actor_params}), metrics


CASES = {
    "wide_act": ({"act": _wide_act}, "act returns shape (3,), but the env's action is one array of shape (2,)"),
    "vector_metric": ({"update": _vector_metric}, "update's metrics must be scalars"),
    "state_grows": ({"update": _state_grows}, "update returns a state of another structure"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_broken_plugin_agent_is_refused_by_name_before_compiling(case):
    methods, says = CASES[case]
    name = _broken(f"broken_{case}", **methods)
    with pytest.raises(BadInput, match="agent 'broken_") as caught:
        make_train(tiny_config(algo=name))
    text = str(caught.value)
    assert says in text and f"agent {name!r} (broken_plugin)" in text and "\n" not in text


def test_the_cli_refuses_it_in_one_line(cli_in_process, tmp_path):
    name = _broken("broken_cli", act=_wide_act)
    done = cli_in_process("train", *TINY_CLI, "--algo", name, "--out", str(tmp_path / "run"))
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert "act returns shape (3,)" in lines[0] and not (tmp_path / "run").exists()


def test_the_example_plugin_agent_keeps_the_contract():
    agents.register("fixed_sac_contract", _example(), replace=True)
    program = make_train(tiny_config(algo="fixed_sac_contract"))
    assert program.agent.action_size == 2  # the mass-spring-damper pushes in 2-D
