"""Robustness of AAC: the same trained weights, with and without the adviser, under model error
and disturbances that training never saw.

For every env of a finished sweep (default: the GPU rerun of the paper sweep under
``results/beyond/sweeps/paper``), every actor (20 per env) is evaluated on the env's fixed
evaluation episodes by ``aac-jax eval``'s own code (``aac_jax.run.reevaluate.evaluate_dir``)
under no adviser, the paper's PID (1.3, 0.1, 0.1), and the PID and adaptive adviser that
``experiments/beyond_advisers.py`` chose on its tuning set, in each cell:

* nominal;
* mass x0.7 and x1.3 (an env config field, ``--env-set mass=...``; the robot arm's joints are
  driven by torque through fixed MJCF inertias and its config has no mass: n/a);
* actuator gain x0.8 and a constant input disturbance (``--perturb``, envs/perturbed.py);
* Gaussian sensor noise on the state observation.

Writes ``results/beyond/robustness.json``; ``experiments/beyond_report.py`` turns it into the
table of ``results/beyond/REPORT.md``.  Each cell is what this command would print::

    aac-jax eval --run results/beyond/sweeps/paper --eval-adviser 1,0,0 --eval-adviser 1.3,0.1,0.1 \\
        --perturb input_disturbance=0.1
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from typing import Optional

import numpy as np

from aac_jax.cli import parse_script
from aac_jax.files import read_json, write_json
from aac_jax.xla import cpu_backend

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUNS = os.path.join(ROOT, "results", "beyond", "sweeps", "paper")
OUT = os.path.join(ROOT, "results", "beyond")

MASS = {"mass_spring_damper": 0.5, "quadcopter": 0.5}
"""The paper variant's mass (kg) of each env that has a mass field."""
DISTURBANCE = 0.1
"""Constant input disturbance, in action units (10 % of the command range)."""
NOISE = 0.05
"""Standard deviation of the sensor noise on the state observation."""


def cells(env: str) -> list[tuple[str, tuple, dict]]:
    """``(name, env_set, perturbation fields)`` of every robustness cell of ``env``."""
    rows = [("nominal", (), {})]
    if env in MASS:
        rows += [(f"mass x{f:g}", (("mass", MASS[env] * f),), {}) for f in (0.7, 1.3)]
    rows += [
        ("actuator gain x0.8", (), {"actuator_gain": 0.8}),
        (f"input disturbance +{DISTURBANCE:g}", (), {"input_disturbance": DISTURBANCE}),
        (f"sensor noise {NOISE:g}", (), {"observation_noise": NOISE}),
    ]
    return rows


@dataclasses.dataclass(frozen=True)
class Args:
    """The quoted advisers under model error and disturbances."""

    runs: str = RUNS
    """A finished sweep folder (one subfolder per env)."""
    advisers: str = os.path.join(OUT, "advisers.json")
    """beyond_advisers.py output."""
    envs: Optional[tuple[str, ...]] = None
    """Envs to measure (default: all)."""
    out: str = os.path.join(OUT, "robustness.json")
    """JSON file to write."""


def main(argv=None) -> int:
    cpu_backend.configure()
    args = parse_script(Args, argv, __doc__)

    import jax

    from aac_jax.advising.specs import PAPER_EVAL, spec_of
    from aac_jax.envs import perturbed
    from aac_jax.run import reevaluate

    chosen = {e["env"]: e["chosen"] for e in read_json(args.advisers)["envs"]}
    envs = args.envs or read_json(os.path.join(args.runs, "config.json"))["spec"]["envs"]
    report = {
        "command": "python experiments/beyond_robustness.py " + " ".join(sys.argv[1:] if argv is None else argv),
        "device": jax.devices()[0].device_kind,
        "disturbance": DISTURBANCE,
        "noise": NOISE,
        "envs": [],
    }
    start = time.perf_counter()
    for env in envs:
        if env not in chosen:
            raise SystemExit(f"{args.advisers} has no chosen advisers for {env}; run beyond_advisers.py first")
        advisers = {
            "none": (1.0, 0.0, 0.0),
            "paper PID": PAPER_EVAL,
            "tuned PID": spec_of(chosen[env]["tuned PID"]),
            "tuned adaptive": spec_of(chosen[env]["tuned adaptive"]),
        }
        run_dir = os.path.join(args.runs, env)
        entry = {"env": env, "advisers": {k: list(spec_of(v)) for k, v in advisers.items()}, "cells": []}
        for name, env_set, fields in cells(env):
            perturbation = perturbed.Perturbation(**fields) if fields else None
            rows = reevaluate.evaluate_dir(run_dir, list(advisers.values()), env_set, perturbation)
            per_adviser = {}
            for a, label in enumerate(advisers):
                mine = rows[a :: len(advisers)]  # evaluate_dir: every run group, then every adviser
                per_adviser[label] = {
                    k: [v for r in mine for v in r[k]["per_run"]] for k in ("steady_state_error", "success_rate")
                }
            entry["cells"].append({"name": name, "env_set": [list(kv) for kv in env_set], **fields, **per_adviser})
            sse = {k: float(np.nanmean(v["steady_state_error"])) for k, v in per_adviser.items()}
            print(
                f"{env}, {name}: " + ", ".join(f"{k} {v:.4f}" for k, v in sse.items()),
                f"({time.perf_counter() - start:.0f} s)",
                flush=True,
            )
        report["envs"].append(entry)
    write_json(args.out, report, indent=1)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
