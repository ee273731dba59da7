"""The device-memory checks: the state estimate against the bytes a real state holds, and both
refusals against a limit it cannot fit."""

from __future__ import annotations

import jax
import pytest
from helpers import tiny_config

from aac_jax.core.train import make_train
from aac_jax.errors import BadInput
from aac_jax.xla import memory


@pytest.fixture(scope="module")
def program():
    return make_train(tiny_config())


def test_the_state_estimate_is_the_bytes_a_real_state_holds(program):
    from aac_jax.run import driver

    real = jax.vmap(program.init)(driver.seed_keys([1, 2, 3]))
    assert memory.state_bytes(program, 3) == sum(leaf.nbytes for leaf in jax.tree.leaves(real))


def test_the_state_check_refuses_what_cannot_fit_and_says_how_many_do(program):
    one = memory.state_bytes(program, 1)
    assert memory.check_memory(program, 4, "train", "seeds", "fewer seeds", limit=10 * one) == 4 * one
    with pytest.raises(BadInput, match=r"train: 20 seeds need about .* GiB of state .*about 8 seeds fit: fewer seeds"):
        memory.check_memory(program, 20, "train", "seeds", "fewer seeds", limit=10 * one)


def test_the_compiled_chunk_is_refused_when_xla_counts_more_than_the_limit(program):
    from aac_jax.run import driver

    keys = driver.seed_keys([1, 2])
    compiled = driver.compile_chunk(program, keys)
    memory.check_program_memory(compiled, "train", limit=2**40)  # a terabyte: fits
    with pytest.raises(BadInput, match="the compiled training chunk needs about .* GiB of device memory at once"):
        memory.check_program_memory(compiled, "train", limit=1024)
