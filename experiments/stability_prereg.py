"""Score the pre-registered stability test (``experiments/stability_rule_v2.toml``) on sweeps trained
after it was committed: per env and seed set, the identified model's verdict on the rule's
adviser against whether that adviser made the actor's steady-state error worse.

    python experiments/stability_prereg.py --sweep results/paper32/paper32_a \\
        --sweep results/paper32/paper32_b --out results/beyond/stability_prereg

Two things are checked before anything is scored, and either refuses the run:

- the rule's SHA-256 must equal the one registered beside it (``<rule>.sha256``): a rule edited
  after the outcomes were seen is refused, not scored;
- the code that scores must be the registered code: the rule's ``[code]`` table holds the SHA-256
  of this script, of every module of ``aac_jax`` (a superset of what it imports) and of the envs'
  model files, and each one is compared with the file Python actually imports. After the package has
  moved on, score from the registered commit (``git worktree add DIR COMMIT``), as
  ``make paper32-report`` does.

``--print-code-pins`` prints the ``[code]`` table of the code as it is now (what a new
registration records). Writes ``<out>/prereg.json`` and ``<out>/PREREG.md``: per env, the rule's
one primary result (informative, not informative, or no verdict), then the confusion matrices,
sensitivity, specificity, PPV and NPV with Wilson 95 % intervals and coverage behind it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import os
import sys
import time
import tomllib
from typing import Annotated, Optional

import numpy as np
import tyro

from aac_jax.cli import parse_script, script_error
from aac_jax.files import write_json, write_text
from aac_jax.reports.stats import interval_text
from aac_jax.xla import cpu_backend

HERE = os.path.dirname(os.path.abspath(__file__))
RULE = os.path.join(HERE, "stability_rule_v2.toml")
VERDICTS = ("per dimension", "coupled")
SCORER = os.path.abspath(__file__)
# The package data the envs read at run time (their MuJoCo models), pinned beside the modules.
DATA_PACKAGES = ("aac_jax.envs",)


class RuleError(ValueError):
    pass


def sha256_of(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def package_modules() -> dict[str, str]:
    """Module name -> source file of every module of the aac_jax package (aac_jax.envs, which
    lives in its own folder, included). All of them, not only what the scorer imports by name: the
    agent and env registries import modules by string, which no reading of the source can follow."""
    import pkgutil

    files = {}
    for package in ("aac_jax", "aac_jax.envs"):
        spec = importlib.util.find_spec(package)
        files[package] = spec.origin
        for info in pkgutil.walk_packages(spec.submodule_search_locations, package + "."):
            files[info.name] = importlib.util.find_spec(info.name).origin
    return dict(sorted(files.items()))


def data_files() -> dict[str, str]:
    """``package/file`` -> path of each pinned package's data files (the envs' models)."""
    out = {}
    for package in DATA_PACKAGES:
        folder = os.path.dirname(importlib.util.find_spec(package).origin)
        for name in sorted(os.listdir(folder)):
            if not name.endswith((".py", ".pyc")) and os.path.isfile(os.path.join(folder, name)):
                out[f"{package}/{name}"] = os.path.join(folder, name)
    return out


def code_pins(script: str = SCORER) -> dict:
    """The ``[code]`` table a registration records: the SHA-256 of the scorer, of every module of
    the package and of the envs' data files, as they are now."""
    return {
        "scorer": sha256_of(script),
        "modules": {name: sha256_of(path) for name, path in package_modules().items()},
        "data": {name: sha256_of(path) for name, path in data_files().items()},
    }


def check_code(rule: dict, script: str = SCORER) -> None:
    """Refuse to score unless this script and every module and data file the rule pins hash as
    registered. A rule that pins no code (the first registration) is refused too."""
    code = rule.get("code")
    if not code or "modules" not in code or "scorer" not in code:
        raise RuleError(
            "this rule pins no code (no [code] table with scorer and modules): its scorer could have changed "
            "after registration; score a registration that pins its code (experiments/stability_rule_v2.toml)"
        )
    now = code_pins(script)
    differ = ["the scorer"] if now["scorer"] != code["scorer"] else []
    for table in ("modules", "data"):
        for name, digest in code.get(table, {}).items():
            if now[table].get(name) != digest:
                differ.append(name)
    added = sorted(set(now["modules"]) - set(code["modules"]))
    if differ or added:
        where = f" (registered at commit {code['commit']}: score from `git worktree add DIR {code['commit']}`)"
        raise RuleError(
            f"the code that would score differs from the registered code{where if 'commit' in code else ''}: "
            + ", ".join(differ + [f"{n} (not registered)" for n in added])
        )


def pins_toml(pins: dict, commit: str) -> str:
    """The ``[code]`` table as TOML text, for a new registration."""
    lines = ["[code]", f'commit = "{commit}"', f'scorer = "{pins["scorer"]}"', "", "[code.modules]"]
    lines += [f'"{n}" = "{d}"' for n, d in pins["modules"].items()]
    lines += ["", "[code.data]"] + [f'"{n}" = "{d}"' for n, d in pins["data"].items()]
    return "\n".join(lines) + "\n"


def load_rule(path: str, registered: str | None = None) -> tuple[dict, str]:
    """The rule and its SHA-256, refused when the hash differs from the registered one."""
    data = open(path, "rb").read()
    digest = hashlib.sha256(data).hexdigest()
    registered = registered or os.path.splitext(path)[0] + ".sha256"
    expected = open(registered).read().split()[0] if os.path.isfile(registered) else None
    if expected != digest:
        raise RuleError(
            f"{path} has SHA-256 {digest}, but {registered} registers {expected}: the rule changed after "
            "registration; register a new rule (new file and hash) instead of editing this one"
        )
    return tomllib.loads(data.decode()), digest


def classify(verdicts: list[str], positive: list[str]) -> np.ndarray:
    """+1 predicted made worse, 0 predicted not, -1 no verdict."""
    return np.array([1 if v in positive else (0 if v == "stable" else -1) for v in verdicts])


def confusion(predicted: np.ndarray, worse: np.ndarray, level: float) -> dict:
    """Counts and the four rates with Wilson intervals; abstentions counted apart."""
    from aac_jax.reports import stats

    judged = predicted >= 0
    tp = int(np.sum(judged & (predicted == 1) & worse))
    fp = int(np.sum(judged & (predicted == 1) & ~worse))
    tn = int(np.sum(judged & (predicted == 0) & ~worse))
    fn = int(np.sum(judged & (predicted == 0) & worse))
    rate = lambda k, n: stats.wilson(k, n, level).as_dict()  # noqa: E731
    return {
        "tp": tp,
        "fp": fp,
        "tn": tn,
        "fn": fn,
        "no_verdict_worse": int(np.sum(~judged & worse)),
        "no_verdict_not_worse": int(np.sum(~judged & ~worse)),
        "actors": int(len(predicted)),
        "made_worse": int(np.sum(worse)),
        "coverage": rate(int(np.sum(judged)), int(len(predicted))),
        "sensitivity": rate(tp, tp + fn),
        "specificity": rate(tn, tn + fp),
        "ppv": rate(tp, tp + fp),
        "npv": rate(tn, tn + fn),
    }


def informative(c: dict, above: float) -> bool:
    return bool(c["sensitivity"]["low"] > above and c["specificity"]["low"] > above)


def decide(c: dict, score: dict) -> tuple[str, str]:
    """The rule's three-valued result for one confusion matrix, and why: "no verdict" below the
    registered coverage or with too few judged actors of either outcome, else "informative" or
    "not informative" by the Wilson criterion."""
    judged = c["tp"] + c["fp"] + c["tn"] + c["fn"]
    coverage = judged / c["actors"] if c["actors"] else 0.0
    if coverage < score["min_coverage"]:
        return "no verdict", f"coverage {judged}/{c['actors']} below {score['min_coverage']:g}"
    worse, not_worse = c["tp"] + c["fn"], c["tn"] + c["fp"]
    if min(worse, not_worse) < score["min_judged_per_class"]:
        return "no verdict", (
            f"{worse} made-worse and {not_worse} not-made-worse actors judged; "
            f"needs {score['min_judged_per_class']} of each"
        )
    above = score["informative_above"]
    sens, spec = c["sensitivity"]["low"], c["specificity"]["low"]
    why = f"lower bounds: sensitivity {sens:.2f}, specificity {spec:.2f} (both must exceed {above:g})"
    return ("informative" if informative(c, above) else "not informative"), why


def score_env(env_dir: str, rule: dict) -> dict:
    """Every actor of one sweep env: its verdicts (both kinds, both thresholds) and outcome."""
    import jax

    from aac_jax.advising.specs import spec_of
    from aac_jax.design import stability as st
    from aac_jax.files import read_json
    from aac_jax.reports import stats
    from aac_jax.run import checkpoint

    program, runs, actors = checkpoint.load_actors(env_dir)
    env = program.env
    probe = rule["probe"]
    settings = st.ProbeSettings(**{k: probe[k] for k in ("episodes", "steps", "amplitude", "hold", "skip")})
    models = st.identify_actors(program.agent.policy, actors, env, jax.random.PRNGKey(probe["seed"]), settings)
    adviser = spec_of(rule["adviser"])
    metrics = read_json(os.path.join(env_dir, "metrics.json"), "sweep metrics")
    advisers = [spec_of(g) for g in metrics["eval_advisers"]]
    if adviser not in advisers or not any(a.is_identity for a in advisers):
        raise RuleError(f"{env_dir} was not evaluated with both no adviser and the rule's {adviser.label}")
    sse = stats.last_k_mean(np.asarray(metrics["eval"]["steady_state_error"], np.float64), rule["outcome"]["last_k"])
    none = next(i for i, a in enumerate(advisers) if a.is_identity)
    worse = sse[:, advisers.index(adviser)] > sse[:, none]
    dims = rule["verdict"]["judged_dims"].get(env.name)
    verdicts = {}
    for kind in VERDICTS:
        judge = st.coupled_verdict if kind == "coupled" else st.model_verdict
        for min_r2 in (rule["verdict"]["min_r2"], rule["verdict"]["secondary_min_r2"]):
            verdicts[f"{kind}, R^2 >= {min_r2:g}"] = [
                str(judge(m, adviser.kp, adviser.ki, adviser.kd, min_r2, dims)[0]) for m in models
            ]
    return {
        "env": env.name,
        "actors": [str(r) for r in runs],
        "made_worse": worse.tolist(),
        "sse_none": sse[:, none].round(6).tolist(),
        "sse_advised": sse[:, advisers.index(adviser)].round(6).tolist(),
        "r2": [m.r2.round(4).tolist() for m in models],
        "verdicts": verdicts,
    }


@dataclasses.dataclass(frozen=True, kw_only=True)
class Args:
    """Score the pre-registered stability test."""

    sweep: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """A finished sweep folder (repeatable; at least one unless --print-code-pins)."""
    rule: str = RULE
    """The registered rule (TOML); its .sha256 beside it."""
    out: str = "results/beyond/stability_prereg"
    """Output folder."""
    print_code_pins: Optional[str] = None
    """Print the [code] table of the code as it is now, naming this COMMIT, and exit (for a new registration)."""


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if args.print_code_pins is not None:
        print(pins_toml(code_pins(), args.print_code_pins), end="")
        return 0
    if not args.sweep:
        script_error("give at least one --sweep")
    try:
        rule, digest = load_rule(args.rule)
        check_code(rule)
    except (RuleError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    cpu_backend.configure()
    start = time.perf_counter()
    scored = {}
    for sweep in args.sweep:
        name = os.path.basename(os.path.normpath(sweep))
        envs = sorted(e for e in os.listdir(sweep) if os.path.isfile(os.path.join(sweep, e, "metrics.json")))
        if not envs:
            print(f"error: {sweep} holds no finished sweep env (no <env>/metrics.json)", file=sys.stderr)
            return 2
        for env in envs:
            try:
                scored[(name, env)] = score_env(os.path.join(sweep, env), rule)
            except RuleError as err:
                print(f"error: {err}", file=sys.stderr)
                return 2
            print(f"{name}/{env}: {len(scored[(name, env)]['actors'])} actors scored", flush=True)
    report = summarise(scored, rule, digest, args, argv if argv is not None else sys.argv[1:])
    report["wall_s"] = round(time.perf_counter() - start, 1)
    os.makedirs(args.out, exist_ok=True)
    write_json(os.path.join(args.out, "prereg.json"), report, indent=1)
    write_text(os.path.join(args.out, "PREREG.md"), markdown(report) + "\n")
    print(f"wrote {args.out}/prereg.json, PREREG.md")
    return 0


def summarise(scored: dict, rule: dict, digest: str, args, argv: list) -> dict:
    """Confusion matrices per (seed set, env, verdict) and pooled over the sets."""
    level, positive = rule["score"]["level"], rule["verdict"]["positive"]
    primary = f"{rule['verdict']['primary']}, R^2 >= {rule['verdict']['min_r2']:g}"
    sets = sorted({s for s, _ in scored})
    envs = sorted({e for _, e in scored})
    tables = []
    for env in envs:
        for group in [*sets, "pooled"]:
            members = [scored[(s, env)] for s in sets if (s, env) in scored and group in (s, "pooled")]
            if not members:
                continue
            worse = np.concatenate([np.asarray(m["made_worse"], bool) for m in members])
            for verdict in members[0]["verdicts"]:
                predicted = np.concatenate([classify(m["verdicts"][verdict], positive) for m in members])
                c = confusion(predicted, worse, level)
                tables.append(
                    {
                        "env": env,
                        "seed_set": group,
                        "verdict": verdict,
                        "primary": verdict == primary,
                        **c,
                        "informative": informative(c, rule["score"]["informative_above"]),
                    }
                )
    return {
        "rule": os.path.relpath(args.rule),
        "rule_sha256": digest,
        "rule_content": rule,
        "sweeps": args.sweep,
        "primary": primary,
        "results": results(tables, rule["score"]),
        "tables": tables,
        "actors": {f"{s}/{e}": v for (s, e), v in scored.items()},
        "command": "python experiments/stability_prereg.py " + " ".join(argv),
    }


def results(tables: list[dict], score: dict) -> list[dict]:
    """Per env: the rule's result on the primary verdict for the primary group (the pooled sets),
    each set's own result, and whether every set alone reached the primary result (replicated)."""
    out = []
    for env in dict.fromkeys(t["env"] for t in tables):
        rows = {t["seed_set"]: t for t in tables if t["env"] == env and t["primary"]}
        decided = {group: decide(t, score) for group, t in rows.items()}
        primary = score["primary_group"]
        per_set = {g: {"result": r, "why": w} for g, (r, w) in decided.items() if g != primary}
        result, why = decided[primary]
        out.append(
            {
                "env": env,
                "group": primary,
                "result": result,
                "why": why,
                "per_set": per_set,
                "replicated": bool(per_set) and all(s["result"] == result for s in per_set.values()),
            }
        )
    return out


def _rate(r: dict) -> str:
    if np.isnan(r["point"]):
        return "n/a"
    return interval_text(r, ".2f")


def markdown(report: dict) -> str:
    rule = report["rule_content"]
    a = rule["adviser"]
    score = rule["score"]
    sets = sorted({g for r in report["results"] for g in r["per_set"]})
    lines = [
        "# The pre-registered stability test, scored\n",
        f"Rule: `{report['rule']}`, SHA-256 `{report['rule_sha256']}` (registered in "
        f"`{os.path.splitext(report['rule'])[0]}.sha256`, committed before the actors below were trained). "
        f"Scored by code registered at commit `{rule['code'].get('commit', '?')}` (scorer SHA-256 "
        f"`{rule['code']['scorer']}`; every one of the {len(rule['code']['modules'])} pinned modules and "
        f"{len(rule['code'].get('data', {}))} data files checked before scoring).\n",
        f"## The rule's result (primary verdict **{report['primary']}**, on the {score['primary_group']} sets)\n",
        "An env's result is **no verdict** when under "
        f"{score['min_coverage']:.0%} of its actors get a verdict, or fewer than {score['min_judged_per_class']} "
        "judged actors were made worse or not; otherwise **informative** when the Wilson intervals of sensitivity "
        f"and specificity both lie wholly above {score['informative_above']:g}, else **not informative**. "
        "Each set alone is scored by the same rule; 'replicated' says whether both reached the pooled result.\n",
        "| env | result (pooled) | why | " + " | ".join(f"{s} alone" for s in sets) + " | replicated |",
        "|---|---|---|" + "---|" * len(sets) + "---|",
    ]
    for r in report["results"]:
        alone = " | ".join(r["per_set"][s]["result"] if s in r["per_set"] else "-" for s in sets)
        lines.append(
            f"| {r['env']} | **{r['result']}** | {r['why']} | {alone} | {'yes' if r['replicated'] else 'no'} |"
        )
    lines += [
        "",
        "## Every verdict behind it\n",
        "Prediction: the identified model's verdict on "
        f"PID({a[0]:g}, {a[1]:g}, {a[2]:g}, T={a[3]:g}); outcome: that adviser's mean steady-state error over the last "
        f"{rule['outcome']['last_k']} evaluations above no adviser's on the same weights ('made worse'). Positive = "
        f"predicted {' or '.join(rule['verdict']['positive'])}. Primary verdict: **{report['primary']}**. Intervals: "
        f"Wilson {rule['score']['level']:.0%}. Informative (the rule's own criterion): sensitivity and specificity "
        f"both above {rule['score']['informative_above']:g} with their whole intervals.\n",
        f"Sweeps: {', '.join(f'`{s}`' for s in report['sweeps'])}. Command: `{report['command']}`\n",
        "| env | seed set | verdict | actors | made worse | TP / FP / TN / FN | no verdict (worse / not) | coverage | "
        "sensitivity | specificity | PPV | NPV | informative |",
        "|---|---|---|---:|---:|---|---|---|---|---|---|---|---|",
    ]
    for t in report["tables"]:
        name = f"**{t['verdict']}**" if t["primary"] else t["verdict"]
        lines.append(
            f"| {t['env']} | {t['seed_set']} | {name} | {t['actors']} | {t['made_worse']} | "
            f"{t['tp']} / {t['fp']} / {t['tn']} / {t['fn']} | {t['no_verdict_worse']} / {t['no_verdict_not_worse']} | "
            f"{_rate(t['coverage'])} | {_rate(t['sensitivity'])} | {_rate(t['specificity'])} | {_rate(t['ppv'])} | "
            f"{_rate(t['npv'])} | {'yes' if t['informative'] else 'no'} |"
        )
    lines += [
        "",
        "What the test can tell: a verdict is a statement about the identified linear error model, so it can only "
        "be as right as the fit (coverage says how often the fit was good enough to judge). What it cannot tell: "
        "'made worse' here also counts actors a stable adviser slows down or leaves with a larger residual for "
        "reasons a linear model does not hold (saturation, the transient the fit skips), so a false negative is "
        "not always a wrong stability call.",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
