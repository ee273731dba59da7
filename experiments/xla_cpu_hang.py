"""Reproducer of the XLA:CPU execution hang (docs/cpu-backend.md).

Runs the test suite's small training config for 3 runs with vmapped hyperparameters,
chunk after chunk, for ``--seconds``; a watchdog reports a hang when no chunk has
finished for ``--watchdog`` seconds, and writes the native stacks of every thread with
gdb (when gdb is installed) before exiting with status 3.

    python experiments/xla_cpu_hang.py --seconds 540                        # aac_jax's one-worker pool
    AAC_JAX_CPU_BACKEND=default python experiments/xla_cpu_hang.py          # JAX's default pool
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import threading
import time
from typing import Optional

import jax
import jax.numpy as jnp

from aac_jax import make_train, stack_hparams, traced_hparams
from aac_jax.cli import parse_script
from aac_jax.core.presets import SMALL_CONFIG  # noqa: E402  (the test suite's small run, the one the hang was first seen in)
from aac_jax.files import write_json
from aac_jax.run import driver as runner
from aac_jax.xla import cpu_backend


@dataclasses.dataclass(frozen=True)
class Args:
    """Watch the training program for the XLA:CPU hang."""

    seconds: float = 540.0
    """How long to keep training."""
    watchdog: float = 45.0
    """A chunk slower than this counts as hung."""
    stacks: str = "xla_cpu_hang_stacks.txt"
    """Where gdb's stacks go on a hang."""
    out: Optional[str] = None
    """Optional JSON with the outcome."""


def main(argv=None):
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    args = parse_script(Args, argv, __doc__)

    program = make_train(SMALL_CONFIG)
    plain = traced_hparams(SMALL_CONFIG)
    advised = traced_hparams(
        SMALL_CONFIG, dataclasses.replace(SMALL_CONFIG.hyper, train_adviser=(1.3, 0.01, 0.01, 0.1))
    )
    hparams = stack_hparams([plain, plain, advised])
    keys = jnp.stack([jax.random.PRNGKey(7), jax.random.PRNGKey(8), jax.random.PRNGKey(7)])
    driver = runner.start_chunks(program, keys, hparams)  # the CLI's driver: compiled once, state donated
    initial = driver.to_host(driver.state)
    workers = cpu_backend.intra_op_workers()
    done = {"chunks": 0, "last": float("inf")}  # armed once the first chunk (and its compile) is done

    def report(outcome: str, elapsed: float):
        line = {
            "outcome": outcome,
            "chunks": done["chunks"],
            "seconds": round(elapsed, 1),
            "intra_op_workers": workers,
            "jax": jax.__version__,
        }
        print(json.dumps(line), flush=True)
        if args.out:
            write_json(args.out, line)

    start = time.time()

    def watchdog():
        while True:
            time.sleep(1.0)
            if time.time() - done["last"] > args.watchdog:
                if shutil.which("gdb"):
                    with open(args.stacks, "w") as f:
                        subprocess.run(
                            ["gdb", "-p", str(os.getpid()), "-batch", "-ex", "thread apply all bt 30"],
                            stdout=f,
                            stderr=subprocess.STDOUT,
                        )
                report("hang", time.time() - start)
                os._exit(3)

    threading.Thread(target=watchdog, daemon=True).start()
    while time.time() - start < args.seconds:
        state = driver.adopt(initial)
        for c in range(program.num_chunks):
            state, _ = driver.step(state, c)
            jax.block_until_ready(state)
            done["chunks"] += 1
            done["last"] = time.time()
    report("no hang", time.time() - start)


if __name__ == "__main__":
    main()
