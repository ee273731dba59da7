"""``aac-jax eval-policy`` and ``aac-jax tune-policy``: advisers in front of outside policies
(the authors' ``.pt`` actors, Stable-Baselines3 zips, Python functions, or our runs) on a
Gymnasium goal env, over many episodes on a vector env with one worker process per core.

Both write one output directory, atomically (:mod:`aac_jax.run.outputs`): ``config.json`` (the
command and its settings), ``episodes.json`` (every episode, with its policy), ``traces.npz``
(every episode's per-step distance, in ``episodes.json``'s order, NaN past its end),
``summary.json`` and ``SUMMARY.md`` (95 % intervals, reductions paired by episode against no
adviser, and with several policies also over policies, paired by policy) and ``errors.png``
(each adviser's steady-state error, and its mean distance trace with its spread).
"""

from __future__ import annotations

import dataclasses
import glob
import json
import os
from typing import Annotated, NamedTuple, Optional

import numpy as np
import tyro

from aac_jax.errors import BadInput
from aac_jax.run import flags


@dataclasses.dataclass(frozen=True, kw_only=True)
class PolicyCommand(flags.PluginFlags):
    """Flags of both commands."""

    env: str
    """A Gymnasium goal env: one of ours (aac-jax envs), a Gymnasium-Robotics task (FetchReach-v4,
    HandManipulateBlockRotateParallel-v1, ...: the compat extra), any registered Gymnasium id, or
    MODULE:ID (MODULE imported first, as Gymnasium's own form)."""
    policy: Annotated[tuple[str, ...], tyro.conf.UseAppendAction]
    """FILE.pt (the authors' actors), FILE.zip (Stable-Baselines3), FILE.py:FUNCTION (a Python function
    of one observation dict), or one of our runs DIR[:CELL]; repeat, or give a glob ('seeds/*.zip'), for
    several policies (the seeds of a training, say): then the summary is over policies too."""
    imports: Annotated[tuple[str, ...], tyro.conf.arg(name="import"), tyro.conf.UseAppendAction] = ()
    """A MODULE (or FILE.py) to import first, for a third-party env it registers (e.g. --import panda_gym);
    repeat for more. The working directory is searched first."""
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
    """Output directory (default runs/<command>-<env>-<policy>, the policy's file name or the set's)."""
    overwrite: bool = False
    """Replace a non-empty --out (only one aac-jax wrote)."""
    no_progress: bool = False
    """No progress bar."""
    stop_at_terminated: bool = False
    """End an episode when the env says terminated (default: step on to --steps, so the steady state is the
    goal held, not the approach; for envs whose state after termination means nothing)."""

    def sources(self) -> list[str]:
        """The policies, globs expanded (sorted), each once."""
        found = []
        for given in self.policy:
            matches = sorted(glob.glob(given)) if glob.has_magic(given) else [given]
            if not matches:
                raise BadInput(f"--policy {given!r} matches no file")
            found += [m for m in matches if m not in found]
        if not found:
            raise BadInput("give at least one --policy")
        return found

    def settings(self, name: str):
        from aac_jax import files
        from aac_jax.outside import pretrained

        files.check_out_text(self.out, "--out")
        pretrained.import_modules(self.imports)
        pretrained.check_env_id(self.env)
        steps = self.steps or pretrained.default_steps(self.env)
        window = self.window or max(1, steps // 10)
        if window > steps:
            raise BadInput(f"--window must be at most --steps = {steps}, got {window}")
        searching = getattr(self, "search", None) is not None
        advisers = list(self.adviser) or ([] if searching else pretrained.authors_grid(self.env))
        sources = self.sources()
        env_name = self.env.replace(":", "-").replace(os.sep, "-")
        out = self.out or os.path.join("runs", f"{name}-{env_name}-{policy_label(sources)}")
        return steps, window, advisers, self.jobs or pretrained.cpu_jobs(), out, sources

    def record(self, steps: int, window: int, jobs: int, sources: list, **more) -> dict:
        """config.json: the command line and the settings it ran with."""
        return {"command": command_line(), "env": self.env, "policies": sources, "imports": list(self.imports),
                "steps": steps, "window": window, "jobs": jobs, "stop_at_terminated": self.stop_at_terminated,
                **more}  # fmt: skip

    def lengths(self, rows, steps: int, episodes: int) -> str:
        """The episode-length line (``episodes``: how many the summaries ``rows`` hold); a one-line warning on
        stderr when episodes ended before --steps."""
        import sys

        from aac_jax.outside import summaries

        shortest = min(s.shortest for s in rows)
        if shortest < steps:
            cause = "at terminated (--stop-at-terminated)" if self.stop_at_terminated else "at the env's own time limit"
            print(
                f"warning: episodes ended before --steps {steps} (the shortest ran {shortest} steps, {cause}); "
                "the steady-state error is then over fewer steps than asked",
                file=sys.stderr,
            )
        return summaries.episode_lengths(rows, steps, episodes)

    def write(self, out: str, config: dict, episodes, traces: list, panels: list, markdown: str, steps: int) -> str:
        from aac_jax.reports import plotting
        from aac_jax.run import outputs

        partial = outputs.begin(out, self.overwrite)
        try:
            files = {
                "config.json": config,
                "episodes.json": episodes,
                "summary.json": {name: [s._asdict() for s in summaries] for name, summaries, _ in panels},
            }
            for name, payload in files.items():
                with open(os.path.join(partial, name), "w") as f:
                    json.dump(payload, f, indent=1)
            distance = np.full((len(traces), steps), np.nan, np.float32)
            for i, trace in enumerate(traces):
                distance[i, : len(trace)] = trace
            np.savez_compressed(os.path.join(partial, "traces.npz"), distance=distance)
            with open(os.path.join(partial, "SUMMARY.md"), "w") as f:
                f.write(markdown)
            rows = episodes if isinstance(episodes, list) else episodes["validation"]
            offset = 0 if isinstance(episodes, list) else len(episodes["tuning"])
            by_adviser = {}
            for i, row in enumerate(rows):
                by_adviser.setdefault(row["adviser"], []).append(distance[offset + i])
            plotting.adviser_errors(
                os.path.join(partial, "errors.png"),
                panels,
                title=f"{self.env}, {policy_label(config['policies'])}",
                traces={a: np.stack(v) for a, v in by_adviser.items()},
            )
        except BaseException:
            outputs.discard(partial)
            raise
        return outputs.publish(partial, out)


def policy_label(sources: list) -> str:
    """A name for the policies in an output folder's name: the file's own, or the set's."""

    def one(source: str) -> str:
        path, _, rest = source.rpartition(":") if ":" in source and not os.path.exists(source) else (source, "", "")
        stem = os.path.splitext(os.path.basename(path.rstrip(os.sep)))[0]
        return f"{stem}-{rest}" if rest else stem

    return one(sources[0]) if len(sources) == 1 else f"{one(sources[0])}-and-{len(sources) - 1}-more"


def command_line() -> str:
    from aac_jax.run.commands import command_line as line

    return line()


def _evaluate_all(command: PolicyCommand, env_vec, sources, advisers, seeds, steps, window, traces) -> list:
    """Every policy on the same episodes, through one set of workers; rows name their policy."""
    from aac_jax.outside import policies, pretrained

    rows = []
    for source in sources:
        policy = policies.load_policy(source)
        pretrained.check_env(command.env, steps, advisers, policy)
        rows += [
            r._replace(policy=source)
            for r in pretrained.evaluate(
                command.env, policy, advisers, seeds, steps, window, progress=not command.no_progress,
                vec=env_vec, traces=traces,
            )
        ]  # fmt: skip
    return rows


def summaries_of(rows, several: bool):
    """The panels of a set of episodes: over policies first when there are several, then per policy
    (or, with one, over its episodes); the second item of each is what the star is chosen on."""
    from aac_jax.advising.specs import format_spec
    from aac_jax.outside import pretrained, summaries

    baseline = format_spec(pretrained.NO_ADVISER)
    if not several:
        return [("over episodes", summaries.summarise(rows, baseline))]
    panels = [
        ("over policies (each a policy's mean over its episodes)", summaries.summarise_over_policies(rows, baseline))
    ]
    for source in dict.fromkeys(r.policy for r in rows):
        panels.append(
            (
                f"policy {source}, over its episodes",
                summaries.summarise([r for r in rows if r.policy == source], baseline),
            )
        )
    return panels  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalPolicy(PolicyCommand):
    """Evaluate advisers in front of outside policies on a Gymnasium goal env: every adviser and
    no adviser on the same episodes (reset seeds --first-seed ..), with 95 % intervals."""

    episodes: flags.PositiveInt = 50
    """Episodes per adviser (and per policy)."""
    first_seed: flags.Seed = 100
    """Reset seed of the first episode (the authors' protocol: 100 + i); in [0, 2^32)."""

    def run(self) -> int:
        from aac_jax.advising.specs import format_spec
        from aac_jax.outside import pretrained, summaries
        from aac_jax.run import outputs

        steps, window, advisers, jobs, out, sources = self.settings("eval-policy")
        outputs.check_target(out, self.overwrite)
        seeds = list(range(self.first_seed, self.first_seed + self.episodes))
        everyone = [
            pretrained.NO_ADVISER,
            *(a for a in advisers if format_spec(a) != format_spec(pretrained.NO_ADVISER)),
        ]
        pretrained.check_env(self.env, steps, everyone)
        vec = pretrained.vector_env(
            self.env, steps, max(1, min(jobs, len(seeds))), self.stop_at_terminated, self.imports
        )
        traces = []
        try:
            rows = _evaluate_all(self, vec, sources, everyone, seeds, steps, window, traces)
        finally:
            vec.close()
        panels = summaries_of(rows, len(sources) > 1)
        best = summaries.best_against_baseline(panels[0][1])
        unit = "policies" if len(sources) > 1 else "episodes"
        head = (
            f"{self.env}, {len(sources)} polic{'ies' if len(sources) > 1 else 'y'} ({', '.join(sources)}): "
            f"{len(everyone)} advisers x {self.episodes} episodes (seeds {seeds[0]}..{seeds[-1]}), up to {steps} "
            f"steps, steady-state error = mean distance over the last {window} steps run; intervals over {unit}; "
            f"{summaries.RANKING if best else summaries.NO_WINNER}.\n\n{self.lengths(panels[0][1], steps, len(rows))}"
        )
        tables = "\n\n".join(f"## {name}\n\n{summaries.format_summaries(s, best)}" for name, s in panels)
        print(f"{head}\n\n{tables}")
        config = self.record(steps, window, jobs, sources, seeds=seeds, advisers=[format_spec(a) for a in everyone])
        path = self.write(
            out,
            config,
            [r._asdict() for r in rows],
            traces,
            [(name, s, best) for name, s in panels],
            f"# eval-policy\n\n{head}\n\n{tables}\n",
            steps,
        )
        print(f"\nwrote {path}")
        return 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class TunePolicy(PolicyCommand):
    """Choose an adviser for outside policies on tuning episodes (the candidate whose paired interval of
    steady-state reduction against no adviser lies highest, of those wholly above 0; none if none is),
    among listed candidates or by a gain search (--search), and quote it on held-out validation
    episodes (other reset seeds) against no adviser."""

    tune_episodes: flags.PositiveInt = 30
    """Episodes of the tuning set, which the adviser is chosen on."""
    tune_seed: flags.Seed = 1000
    """Reset seed of the first tuning episode; in [0, 2^32)."""
    validation_episodes: flags.PositiveInt = 50
    """Episodes of the validation set, the chosen adviser's quoted figures."""
    validation_seed: flags.Seed = 2000
    """Reset seed of the first validation episode, in [0, 2^32); the two sets may share no seed."""
    reference: Annotated[tuple[flags.GainsFlag, ...], tyro.conf.UseAppendAction] = ()
    """An adviser to quote beside the chosen one on the validation set (e.g. a published default)."""
    search: Optional[flags.GainsFlag] = None
    """Search the gains of this adviser's kind instead of listing candidates: a coarse grid over the box
    (kp 0.25..3, ki 0..2, and kd 0..1 for PIDs; other numbers, such as sigma, kept from this spec), then
    --search-rounds refinements around the best so far; one policy only."""
    search_rounds: flags.Int = 2
    """Refinements after the coarse grid; >= 0."""

    def run(self) -> int:
        from aac_jax.advising.specs import format_spec, spec_of
        from aac_jax.outside import pretrained, summaries, tuning
        from aac_jax.run import outputs

        steps, window, advisers, jobs, out, sources = self.settings("tune-policy")
        tune_seeds = list(range(self.tune_seed, self.tune_seed + self.tune_episodes))
        validation_seeds = list(range(self.validation_seed, self.validation_seed + self.validation_episodes))
        if set(tune_seeds) & set(validation_seeds):
            raise BadInput(
                f"the tuning seeds {tune_seeds[0]}..{tune_seeds[-1]} and validation seeds "
                f"{validation_seeds[0]}..{validation_seeds[-1]} overlap; move --validation-seed"
            )
        if self.search is not None and (self.adviser or len(sources) > 1):
            raise BadInput("--search explores one policy's gains: give no --adviser, and one --policy")
        if self.search_rounds < 0:
            raise BadInput(f"--search-rounds must be >= 0, got {self.search_rounds}")
        outputs.check_target(out, self.overwrite)
        baseline = format_spec(pretrained.NO_ADVISER)
        if self.search is not None:
            tuned, rounds, cost = self._search(sources[0], tune_seeds, validation_seeds, steps, window, jobs)
            candidates = sorted({r.adviser for r in tuned.tuning} - {baseline})
        else:
            tuned, rounds, cost = self._listed(sources, advisers, tune_seeds, validation_seeds, steps, window, jobs)
            candidates = [format_spec(a) for a in advisers]
        tuning_panels = summaries_of([r for r in tuned.tuning], len(sources) > 1)
        validation = summaries_of([r for r in tuned.validation], len(sources) > 1)
        how = (
            f"a gain search of {spec_of(self.search).label}'s kind over {', '.join(tuning.searched_gains(self.search))} "
            f"({len(candidates)} candidates in {len(rounds)} rounds; cost: {cost} episodes)"
            if self.search is not None
            else f"{len(candidates)} listed candidates"
        )  # fmt: skip
        head = (
            f"{self.env}, {', '.join(sources)}: {how}, up to {steps} steps, steady-state error = mean distance over "
            f"the last {window} steps run; chosen on {self.tune_episodes} tuning episodes (seeds {tune_seeds[0]}..), "
            f"quoted on {self.validation_episodes} held-out ones (seeds {validation_seeds[0]}..); "
            f"{summaries.RANKING.replace('* the adviser', '* chosen: the candidate')} on the tuning set.\n\n"
            f"{self.lengths(tuning_panels[0][1] + validation[0][1], steps, len(tuned.tuning) + len(tuned.validation))}"
        )
        verdict = _chosen_line(tuned.chosen, validation[0][1])
        text = "\n\n".join(
            [head]
            + [f"## tuning set, {n}\n\n{summaries.format_summaries(s, tuned.chosen)}" for n, s in tuning_panels]
            + [f"## validation set, {n}\n\n{summaries.format_summaries(s, tuned.chosen)}" for n, s in validation]
            + ([_rounds_table(rounds)] if rounds else [])
            + [verdict]
        )
        print(text)
        config = self.record(
            steps,
            window,
            jobs,
            sources,
            tune_seeds=tune_seeds,
            validation_seeds=validation_seeds,
            candidates=candidates,
            references=[format_spec(a) for a in self.reference],
            search=None if self.search is None else format_spec(self.search),
            search_rounds=rounds,
            episodes_run=cost,
            chosen=tuned.chosen,
        )
        panels = [(f"tuning set, {n}", s, tuned.chosen) for n, s in tuning_panels[:1]]
        panels += [(f"validation set (held out), {n}", s, tuned.chosen) for n, s in validation[:1]]
        episodes = {
            "tuning": [r._asdict() for r in tuned.tuning],
            "validation": [r._asdict() for r in tuned.validation],
        }
        path = self.write(out, config, episodes, tuned.traces, panels, f"# tune-policy\n\n{text}\n", steps)
        print(f"\nwrote {path}")
        return 0

    def _listed(self, sources, advisers, tune_seeds, validation_seeds, steps, window, jobs):
        """The listed candidates on every policy: the choice on the tuning set (over policies when
        several), the baseline, the choice and the references on the validation set."""
        from aac_jax.advising.specs import format_spec
        from aac_jax.outside import pretrained, summaries

        baseline = format_spec(pretrained.NO_ADVISER)
        candidates = [a for a in advisers if format_spec(a) != baseline]
        if not candidates:
            raise BadInput("no candidate advisers to tune (other than no adviser)")
        pretrained.check_env(self.env, steps, [*candidates, *self.reference])
        n = max(1, min(jobs, max(len(tune_seeds), len(validation_seeds))))
        vec = pretrained.vector_env(self.env, steps, n, self.stop_at_terminated, self.imports)
        traces = []
        try:
            tuning = _evaluate_all(
                self, vec, sources, [pretrained.NO_ADVISER, *candidates], tune_seeds, steps, window, traces
            )
            chosen = summaries.best_against_baseline(summaries_of(tuning, len(sources) > 1)[0][1])
            picked = [c for c in candidates if format_spec(c) == chosen]
            others = [r for r in self.reference if format_spec(r) not in (chosen, baseline)]
            everyone = [pretrained.NO_ADVISER, *picked, *others]
            validation = _evaluate_all(self, vec, sources, everyone, validation_seeds, steps, window, traces)
        finally:
            vec.close()
        return _Tuned(chosen, tuning, validation, traces), [], len(tuning) + len(validation)  # fmt: skip

    def _search(self, source, tune_seeds, validation_seeds, steps, window, jobs):
        from aac_jax.advising.specs import spec_of
        from aac_jax.outside import policies, tuning

        policy = policies.load_policy(source)
        searched = tuning.search(
            self.env, policy, spec_of(self.search), tune_seeds, validation_seeds, steps, window, jobs,
            rounds=self.search_rounds, references=self.reference, progress=not self.no_progress,
            stop_at_terminated=self.stop_at_terminated, imports=self.imports,
        )  # fmt: skip
        tuned = [r._replace(policy=source) for r in searched.tuning]
        validation = [r._replace(policy=source) for r in searched.validation]
        return _Tuned(searched.chosen, tuned, validation, searched.traces), searched.rounds, searched.episodes_run


class _Tuned(NamedTuple):
    """What either way of tuning gives the report."""

    chosen: Optional[str]
    tuning: list
    validation: list
    traces: list
    """Per-step distances, tuning rows then validation rows."""


def _chosen_line(chosen, validation) -> str:
    from aac_jax.advising.specs import label_of
    from aac_jax.outside import summaries

    if chosen is None:
        return (
            "chosen: none. No candidate beat no adviser on the tuning episodes (no paired interval of "
            "steady-state reduction lies wholly above 0), so none is quoted on the validation set"
        )
    quoted = next(s for s in validation if s.adviser == chosen)
    return (
        f"chosen: {label_of(chosen)}; on the validation set its steady-state error is "
        f"{summaries.interval_text(quoted.steady_state_error)}, a reduction of "
        f"{summaries.reduction_text(quoted.steady_state_reduction)} against no adviser (median "
        f"{summaries.reduction_text(quoted.steady_state_median_reduction)})"
    )


def _rounds_table(rounds: list) -> str:
    from aac_jax.advising.specs import label_of

    lines = [
        "## the search, round by round\n",
        "| round | candidates tried | best mean so far (the next centre) |",
        "|---:|---:|---|",
    ]
    lines += [f"| {r['round']} | {len(r['tried'])} | {label_of(r['centre'])} |" for r in rounds]
    return "\n".join(lines)
