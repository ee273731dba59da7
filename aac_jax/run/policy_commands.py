"""``aac-jax eval-policy`` and ``aac-jax tune-policy``: advisers in front of an outside policy
(the authors' ``.pt`` actors, a Stable-Baselines3 zip, or one of our runs) on a Gymnasium goal
env, over many episodes on a vector env with one worker process per core.

Both write one output directory, atomically (:mod:`aac_jax.run.outputs`): ``config.json`` (the
command and its settings), ``episodes.json`` (every episode), ``summary.json`` and
``SUMMARY.md`` (95 % intervals, reductions paired by episode against no adviser) and
``errors.png`` (each adviser's steady-state error).
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Annotated, Optional

import tyro

from aac_jax.errors import BadInput
from aac_jax.run import flags


@dataclasses.dataclass(frozen=True, kw_only=True)
class PolicyCommand:
    """Flags of both commands."""

    env: str
    """A Gymnasium goal env: one of ours (aac-jax envs), a Gymnasium-Robotics task (FetchReach-v4,
    HandManipulateBlockRotateXYZ-v1, ...: the compat extra) or any registered Gymnasium id."""
    policy: str
    """FILE.pt (the authors' actors), FILE.zip (Stable-Baselines3) or one of our runs DIR[:CELL]."""
    adviser: Annotated[tuple[flags.GainsFlag, ...], tyro.conf.UseAppendAction] = ()
    """An adviser (any kind: KP,KI,KD, antiwindup:KP,KI,SIGMA, pose:.../..., ...); repeat for more.
    Default: the authors' grid (kp 1, ki 0.3/0.5/1 x sigma 0.1/0.2/0.3) for Fetch and Hand tasks."""
    steps: Optional[flags.PositiveInt] = None
    """Steps per episode (default: the env's own episode length, the horizon it was trained on)."""
    window: Optional[flags.PositiveInt] = None
    """The steady-state error is the mean distance over the last WINDOW steps (default: 10 % of --steps)."""
    jobs: Optional[flags.PositiveInt] = None
    """Worker processes, one env each (default: one per core)."""
    out: Optional[str] = None
    """Output directory (default runs/<command>-<env>)."""
    overwrite: bool = False
    """Replace a non-empty --out (only one aac-jax wrote)."""
    no_progress: bool = False
    """No progress bar."""
    stop_at_terminated: bool = False
    """End an episode when the env says terminated (default: step on to --steps, so the steady state is the
    goal held, not the approach; for envs whose state after termination means nothing)."""

    def settings(self, name: str):
        from aac_jax.run import pretrained

        steps = self.steps or pretrained.default_steps(self.env)
        window = self.window or max(1, steps // 10)
        if window > steps:
            raise BadInput(f"--window must be at most --steps = {steps}, got {window}")
        advisers = list(self.adviser) or pretrained.authors_grid(self.env)
        out = self.out or os.path.join("runs", f"{name}-{self.env}")
        return steps, window, advisers, self.jobs or pretrained.cpu_jobs(), out

    def record(self, steps: int, window: int, jobs: int, **more) -> dict:
        """config.json: the command line and the settings it ran with."""
        return {"command": _command_line(), "env": self.env, "policy": self.policy, "steps": steps, "window": window,
                "jobs": jobs, "stop_at_terminated": self.stop_at_terminated, **more}  # fmt: skip

    def lengths(self, summaries, steps: int) -> str:
        """The episode-length line; a one-line warning on stderr when episodes ended before --steps."""
        import sys

        from aac_jax.run import pretrained

        shortest = min(s.shortest for s in summaries)
        if shortest < steps:
            cause = "at terminated (--stop-at-terminated)" if self.stop_at_terminated else "at the env's own time limit"
            print(
                f"warning: episodes ended before --steps {steps} (the shortest ran {shortest} steps, {cause}); "
                "the steady-state error is then over fewer steps than asked",
                file=sys.stderr,
            )
        return pretrained.episode_lengths(summaries, steps)

    def write(self, out: str, config: dict, episodes, panels: list, markdown: str) -> str:
        from aac_jax.run import outputs, plotting

        partial = outputs.begin(out, self.overwrite)
        try:
            files = {
                "config.json": config,
                "episodes.json": episodes,
                "summary.json": [[s._asdict() for s in p[1]] for p in panels],
            }
            for name, payload in files.items():
                with open(os.path.join(partial, name), "w") as f:
                    json.dump(payload, f, indent=1)
            with open(os.path.join(partial, "SUMMARY.md"), "w") as f:
                f.write(markdown)
            plotting.adviser_errors(
                os.path.join(partial, "errors.png"),
                panels,
                title=f"{self.env}, {os.path.basename(self.policy.rstrip(os.sep))}",
            )
        except BaseException:
            outputs.discard(partial)
            raise
        return outputs.publish(partial, out)


def _command_line() -> str:
    from aac_jax.run.commands import _command_line as line

    return line()


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalPolicy(PolicyCommand):
    """Evaluate advisers in front of an outside policy on a Gymnasium goal env: every adviser and
    no adviser on the same episodes (reset seeds --first-seed ..), with 95 % intervals."""

    episodes: flags.PositiveInt = 50
    """Episodes per adviser."""
    first_seed: flags.Int = 100
    """Reset seed of the first episode (the authors' protocol: 100 + i)."""

    def run(self) -> int:
        from aac_jax.advising.gains import format_spec
        from aac_jax.run import outputs, policies, pretrained

        steps, window, advisers, jobs, out = self.settings("eval-policy")
        outputs.check_target(out, self.overwrite)
        policy = policies.load_policy(self.policy)
        seeds = list(range(self.first_seed, self.first_seed + self.episodes))
        everyone = [
            pretrained.NO_ADVISER,
            *(a for a in advisers if format_spec(a) != format_spec(pretrained.NO_ADVISER)),
        ]
        rows = pretrained.evaluate(
            self.env,
            policy,
            everyone,
            seeds,
            steps,
            window,
            jobs,
            not self.no_progress,
            stop_at_terminated=self.stop_at_terminated,
        )
        summaries = pretrained.summarise(rows, format_spec(pretrained.NO_ADVISER))
        best = pretrained.best_against_baseline(summaries)
        head = (
            f"{self.env}, policy {self.policy}: {len(everyone)} advisers x {self.episodes} episodes (seeds "
            f"{seeds[0]}..{seeds[-1]}), up to {steps} steps, steady-state error = mean distance over the last "
            f"{window} steps run; {pretrained.RANKING if best else pretrained.NO_WINNER}.\n\n"
            f"{self.lengths(summaries, steps)}"
        )
        table = pretrained.format_summaries(summaries, best)
        print(f"{head}\n\n{table}")
        config = self.record(steps, window, jobs, seeds=seeds, advisers=[format_spec(a) for a in everyone])
        path = self.write(
            out,
            config,
            [r._asdict() for r in rows],
            [("all episodes", summaries, best)],
            f"# eval-policy\n\n{head}\n\n{table}\n",
        )
        print(f"\nwrote {path}")
        return 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class TunePolicy(PolicyCommand):
    """Choose an adviser for an outside policy on tuning episodes (the candidate whose paired interval of
    steady-state reduction against no adviser lies highest, of those wholly above 0; none if none is),
    and quote it on held-out validation episodes (other reset seeds) against no adviser."""

    tune_episodes: flags.PositiveInt = 30
    """Episodes of the tuning set, which the adviser is chosen on."""
    tune_seed: flags.Int = 1000
    """Reset seed of the first tuning episode."""
    validation_episodes: flags.PositiveInt = 50
    """Episodes of the validation set, the chosen adviser's quoted figures."""
    validation_seed: flags.Int = 2000
    """Reset seed of the first validation episode; the two sets may share no seed."""
    reference: Annotated[tuple[flags.GainsFlag, ...], tyro.conf.UseAppendAction] = ()
    """An adviser to quote beside the chosen one on the validation set (e.g. a published default)."""

    def run(self) -> int:
        from aac_jax.advising.gains import format_spec, label_of
        from aac_jax.run import outputs, policies, pretrained

        steps, window, advisers, jobs, out = self.settings("tune-policy")
        tune_seeds = list(range(self.tune_seed, self.tune_seed + self.tune_episodes))
        validation_seeds = list(range(self.validation_seed, self.validation_seed + self.validation_episodes))
        if set(tune_seeds) & set(validation_seeds):
            raise BadInput(
                f"the tuning seeds {tune_seeds[0]}..{tune_seeds[-1]} and validation seeds "
                f"{validation_seeds[0]}..{validation_seeds[-1]} overlap; move --validation-seed"
            )
        outputs.check_target(out, self.overwrite)
        policy = policies.load_policy(self.policy)
        tuned = pretrained.tune(
            self.env,
            policy,
            advisers,
            tune_seeds,
            validation_seeds,
            steps,
            window,
            jobs,
            references=self.reference,
            progress=not self.no_progress,
            stop_at_terminated=self.stop_at_terminated,
        )
        baseline = format_spec(pretrained.NO_ADVISER)
        tuning = pretrained.summarise(tuned.tuning, baseline)
        validation = pretrained.summarise(tuned.validation, baseline)
        head = (
            f"{self.env}, policy {self.policy}: {len(advisers)} candidates, up to {steps} steps, steady-state error = "
            f"mean distance over the last {window} steps run; chosen on {self.tune_episodes} tuning episodes (seeds "
            f"{tune_seeds[0]}..), quoted on {self.validation_episodes} held-out ones (seeds {validation_seeds[0]}..); "
            f"{pretrained.RANKING.replace('* the adviser', '* chosen: the candidate')} on the tuning set.\n\n"
            f"{self.lengths(tuning + validation, steps)}"
        )
        if tuned.chosen is None:
            verdict = (
                "chosen: none. No candidate beat no adviser on the tuning episodes (no paired interval of "
                "steady-state reduction lies wholly above 0), so none is quoted on the validation set"
            )
        else:
            chosen = next(s for s in validation if s.adviser == tuned.chosen)
            sse, cut = chosen.steady_state_error, chosen.steady_state_reduction
            verdict = (
                f"chosen: {label_of(tuned.chosen)}; on the validation set its steady-state error is "
                f"{pretrained.interval_text(sse)}, a reduction of {pretrained.reduction_text(cut)} against no adviser (median per "
                f"episode {pretrained.reduction_text(chosen.steady_state_median_reduction)})"
            )
        text = (
            f"{head}\n\n## tuning set\n\n{pretrained.format_summaries(tuning, tuned.chosen)}\n\n"
            f"## validation set\n\n{pretrained.format_summaries(validation, tuned.chosen)}\n\n{verdict}"
        )
        print(text)
        config = self.record(
            steps,
            window,
            jobs,
            tune_seeds=tune_seeds,
            validation_seeds=validation_seeds,
            candidates=[format_spec(a) for a in advisers],
            references=[format_spec(a) for a in self.reference],
            chosen=tuned.chosen,
        )
        panels = [("tuning set", tuning, tuned.chosen), ("validation set (held out)", validation, tuned.chosen)]
        episodes = {
            "tuning": [r._asdict() for r in tuned.tuning],
            "validation": [r._asdict() for r in tuned.validation],
        }
        path = self.write(out, config, episodes, panels, f"# tune-policy\n\n{text}\n")
        print(f"\nwrote {path}")
        return 0
