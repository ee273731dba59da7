"""The batched init: under ``vmap`` each run's agent is what ``program.init`` gives for that run's
key and settings alone, to the bit (the network init loops over the batch, for compile time:
``aac_jax.xla.batching``), and the rest of its state within rounding."""

import jax
import numpy as np
from helpers import tiny_config

from aac_jax import Hyperparameters, make_train, stack_hparams, traced_hparams
from aac_jax.advising.specs import Gains


def test_the_vmapped_init_gives_each_run_its_own_init_to_the_bit():
    config = tiny_config(algo="td3")
    program = make_train(config)
    keys = jax.random.split(jax.random.PRNGKey(7), 3)
    gains = [Gains(1, 0, 0), Gains(1.3, 0.1, 0.1), Gains(0.8, 0.0, 0.2)]
    hparams = stack_hparams([traced_hparams(config, Hyperparameters(train_adviser=g)) for g in gains])
    batched = jax.jit(jax.vmap(program.init))(keys, hparams)
    alone = jax.jit(program.init)
    for i in range(3):
        one = alone(keys[i], jax.tree.map(lambda a: a[i], hparams))
        # the agent's draws loop over the batch: to the bit; the rest is vmapped as ever (an env
        # reset may round differently batched, by an ulp)
        for got, want in zip(jax.tree.leaves(batched.agent), jax.tree.leaves(one.agent), strict=True):
            np.testing.assert_array_equal(np.asarray(got)[i], np.asarray(want))
        for got, want in zip(jax.tree.leaves(batched), jax.tree.leaves(one), strict=True):
            np.testing.assert_allclose(np.asarray(got)[i], np.asarray(want), rtol=1e-6, atol=1e-8)
    leaves = [np.asarray(x) for x in jax.tree.leaves(batched.agent)]
    assert any(not np.array_equal(x[0], x[1]) for x in leaves)  # two keys, two inits
