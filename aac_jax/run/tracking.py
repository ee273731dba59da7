"""Optional Weights & Biases logging, beside TensorBoard, in the field's convention (CleanRL,
JaxGCRL): one W&B run per trained seed, with its config, its training and evaluation curves,
and a group that gathers the seeds of one setting.

``train`` groups its seeds under the run's name; ``sweep`` groups each (env, HER, training
adviser) cell's seeds, so W&B's grouped view shows a cell's mean and spread.  The curves are
logged when a run's outputs are written (the training is one compiled program; its metrics
come back at the end, as TensorBoard's do), at the env step of each evaluation.  Nothing is
imported or contacted unless ``--wandb`` is given; ``--wandb-mode offline`` (or
``WANDB_MODE=offline``) writes the runs under ``<out>/wandb`` for ``wandb sync`` later.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, Optional, Sequence

import numpy as np

from aac_jax.advising.specs import spec_of
from aac_jax.core import evaluate as eval_lib
from aac_jax.errors import BadInput
from aac_jax.run import results


@dataclasses.dataclass(frozen=True)
class Settings:
    """Where the runs go."""

    project: str = "aac-jax"
    """The W&B project."""
    entity: Optional[str] = None
    """The W&B entity (user or team); default: W&B's own default."""
    name: Optional[str] = None
    """The prefix of the runs' names (default: the output folder's name); each seed's run adds its label."""
    mode: Optional[Literal["online", "offline", "disabled"]] = None
    """online, offline (no network; sync later) or disabled; default: W&B's own (WANDB_MODE)."""


def _wandb():
    try:
        import wandb
    except ImportError:
        raise BadInput("--wandb needs the wandb package: pip install -e '.[tracking]'") from None
    return wandb


def sync_hint(settings: Optional[Settings], out_dir: Optional[str]) -> Optional[str]:
    """The line that says where offline runs are and how to upload them, with the final folder's
    path (W&B's own hint would name the folder in flight); None when nothing is offline."""
    import os

    if settings is None or out_dir is None:
        return None
    offline = settings.mode == "offline" or (settings.mode is None and os.environ.get("WANDB_MODE") == "offline")
    if not offline:
        return None
    folder = os.path.join(os.path.abspath(out_dir), "wandb")
    return f"W&B runs written offline under {folder}; upload them with: wandb sync {folder}/offline-run-*"


WANDB_MODES = ("online", "offline", "disabled", "dryrun", "run")
"""The values W&B takes for WANDB_MODE (dryrun is offline, run is online)."""


def check(settings: Optional[Settings]) -> None:
    """Fail before any work when W&B logging is asked for and cannot be done."""
    import os

    if settings is not None:
        _wandb()
        if not settings.project.strip():
            raise BadInput("--wandb-project must not be empty")
        mode = os.environ.get("WANDB_MODE")
        if settings.mode is None and mode is not None and mode not in WANDB_MODES:
            raise BadInput(
                f"WANDB_MODE={mode!r} is not a W&B mode ({', '.join(WANDB_MODES[:3])}): set one, or pass --wandb-mode"
            )


def log_or_keep(settings: Settings, directory: str, *args) -> list[str]:
    """:func:`log_runs`, and where W&B fails (no API key, no network), the same runs written
    offline under ``directory/wandb`` for a later ``wandb sync``, with one warning line; a run's
    own outputs are never lost to a W&B error."""
    import os
    import sys

    from aac_jax.errors import first_line

    try:
        return log_runs(settings, directory, *args)
    except Exception as err:  # W&B's errors have no common type; the run's outputs matter more
        reason = first_line(err)
    if settings.mode != "offline":
        try:
            ids = log_runs(dataclasses.replace(settings, mode="offline"), directory, *args)
            folder = os.path.join(os.path.abspath(directory), "wandb")
            print(f"warning: W&B logging failed ({reason}); the runs are written offline under {folder} instead: "
                  f"upload them with wandb sync {folder}/offline-run-*", file=sys.stderr)  # fmt: skip
            return ids
        except Exception as err:
            reason = f"{reason}; offline too: {first_line(err)}"
    print(f"warning: W&B logging failed ({reason}); the run's own outputs are written all the same", file=sys.stderr)
    return []


def log_runs(
    settings: Settings,
    directory: str,
    name: str,
    config: dict,
    labels: Sequence[str],
    groups: Sequence[str],
    arrays: dict,
    steps: Sequence[int],
    eval_gains,
) -> list[str]:
    """One W&B run per row of ``arrays`` (a seed or a sweep cell), named ``<name>-<label>`` and
    grouped by ``groups``; returns the runs' ids."""
    wandb = _wandb()
    ids = []
    advisers = [spec_of(g).label.replace(" ", "") for g in eval_gains]
    for i, (label, group) in enumerate(zip(labels, groups)):
        run = wandb.init(
            project=settings.project,
            entity=settings.entity,
            name=f"{settings.name or name}-{label}",
            group=group,
            job_type="train",
            config={**config, "run_label": label},
            dir=directory,
            mode=settings.mode,
            reinit="create_new",
            # its own closing lines name the folder in flight (.partial), which is renamed: see sync_hint
            settings=wandb.Settings(silent=True),
        )
        try:
            for c, step in enumerate(steps):
                row = {
                    f"train/{k}": float(arrays[k][i, c])
                    for k in results.train_fields(arrays)
                    if np.isfinite(arrays[k][i, c])
                }
                for a, adviser in enumerate(advisers):
                    for k in eval_lib.METRICS:
                        row[f"eval/{adviser}/{k}"] = float(np.mean(arrays["eval_" + k][i, c, a]))
                run.log(row, step=int(step))
            run.summary.update({f"final/{a}/{k}": float(np.mean(arrays["eval_" + k][i, -1, j]))
                                for j, a in enumerate(advisers) for k in eval_lib.METRICS})  # fmt: skip
            ids.append(run.id)
        finally:
            run.finish()
    return ids
