"""The compile of each training program a sweep spec holds, on this machine, from no persistent
compile cache: the time to build the program (``make_train``) and to trace, lower and compile its
chunk for all of the spec's runs at once, as the sweep does before it trains. Nothing is run, so
MuJoCo Warp's kernels, which warp builds at their first launch, are not in it.

    python experiments/compile_time.py experiments/fetch_push_gpu_normalised.toml --out "$OUT/compile.json"
"""

from __future__ import annotations

import dataclasses
import sys
import time
from typing import Annotated

import tyro

from aac_jax import files
from aac_jax.cli import parse_script, script_error
from aac_jax.errors import BadInput
from aac_jax.xla import cpu_backend


@dataclasses.dataclass(frozen=True)
class Args:
    """Time the compile of a sweep spec's training programs; write it as JSON."""

    spec: Annotated[str, tyro.conf.Positional]
    """A sweep spec (TOML)."""
    out: str = "compile.json"
    """The JSON to write (an existing file is refused unless --overwrite)."""
    overwrite: bool = False
    """Replace an existing --out file."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    try:  # checked before any work: the folder exists, and a file already there is not replaced unasked
        out = files.file_target(args.out, args.overwrite, "--out")
    except BadInput as err:
        script_error(str(err))
    cpu_backend.configure()  # before JAX starts its CPU backend (docs/cpu-backend.md)
    import jax

    jax.config.update("jax_enable_compilation_cache", False)  # cold: whatever the environment asks for
    from aac_jax.core.train import make_train
    from aac_jax.run import driver
    from aac_jax.run.sweep import spec as sweep_lib

    spec = sweep_lib.load_spec(args.spec)
    rows = []
    for group in sweep_lib.groups(spec):
        config = sweep_lib.program_config(spec, group.env, group.algo)
        begin = time.perf_counter()
        program = make_train(config)
        built = time.perf_counter()
        keys, hparams = sweep_lib.batch(spec, config)
        driver.compile_chunk(program, keys, hparams)
        rows.append({
            "program": group.name, "runs": int(keys.shape[0]), "num_envs": config.num_envs,
            "env_settings": dict(config.env_overrides), "make_train_s": built - begin,
            "trace_lower_compile_s": time.perf_counter() - built,
        })  # fmt: skip
        print(
            f"{group.name}: make_train {rows[-1]['make_train_s']:.1f} s, compile {rows[-1]['trace_lower_compile_s']:.1f} s"
        )
    files.write_json(out, {
        "command": "python experiments/compile_time.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "spec": spec.name, "device": jax.devices()[0].device_kind, "jax": jax.__version__,
        "persistent_cache": jax.config.jax_enable_compilation_cache, "rows": rows,
    })  # fmt: skip
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
