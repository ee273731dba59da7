"""Fly a trained quadcopter policy over MAVLink against the loopback vehicle, with and without
an adviser, against two baselines: the vehicle's own velocity loop as PX4 runs it, and the same
loop at the policy's rate on the telemetry the policy gets. Compare each with the same policy
in the pure simulator. Writes <out>/flight_report.json, FLIGHTS.md and flights.png.

    python experiments/fly_report.py --run results/beyond/sweeps/quad_longer/quadcopter --cell 3 \
        --adviser 0.5,0.05,0.1 --out results/beyond/flights/like_for_like

Each flight is a real `aac-jax sim-vehicle` process and a real `aac-jax fly` process talking
MAVLink 2 (signed) over UDP on 127.0.0.1, in real time; --jobs flights run at once. Both the
flights and the pure sim start in a hover. The defaults fly 20 seeded goals x 2 repeats per
controller and give every mean a 95 % interval over the goals.

    python experiments/fly_report.py --run ... --out results/beyond/flights/like_for_like --check

flies nothing: it recomputes the summary and FLIGHTS.md from the report's own per-flight records
and pure-sim errors and exits 1 when they differ from what is committed.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Annotated

import numpy as np
import tyro

from aac_jax.cli import parse_script, script_error, subprocess_argv
from aac_jax.deploy import frames
from aac_jax.deploy import policy as policy_lib
from aac_jax.deploy.link import free_port
from aac_jax.files import read_json, save_figure, write_json, write_text
from aac_jax.reports.stats import interval_text
from aac_jax.xla import cpu_backend


def _trace(folder):
    rows = [r for r in csv.DictReader(open(os.path.join(folder, "flight.csv"))) if r["phase"] == "flight"]
    t = np.array([float(r["t"]) for r in rows])
    v = np.array([[float(r[f"achieved_{a}"]) for a in "xyz"] for r in rows])
    return t - t[0], v


VEHICLE_LOOP = "vehicle velocity loop (type_mask 3527)"
MATCHED_LOOP = "vehicle velocity loop at the policy's rate, on telemetry"
DOWN_GOALS = (-0.5, 0.0)
"""Range of drawn down-velocity goals, m/s: climbing or level only, so that 30 s of flight
from the 3 m takeoff never reaches the ground."""


def draw_goals(count: int, seed: int, horizontal: float) -> list[str]:
    """``count`` NED velocity goals "n,e,d", north and east uniform in +-``horizontal``, down in
    DOWN_GOALS, from a seeded generator (the same goals on every rerun)."""
    rng = np.random.default_rng(seed)
    north_east = rng.uniform(-horizontal, horizontal, size=(count, 2))
    down = rng.uniform(*DOWN_GOALS, size=(count, 1))
    return [",".join(f"{x:.3f}" for x in row) for row in np.concatenate([north_east, down], axis=1)]


STARTUP_NICENESS = 10


def _start_niced() -> None:
    os.nice(STARTUP_NICENESS)


def _renice(pid: int) -> None:
    """Back to the normal priority; where that is not allowed (not root), the flight keeps the
    lower one, as every other flight does."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, 0)
    except (PermissionError, ProcessLookupError):
        pass


def _fly(job, run, key, work, duration, window, takeoff, vehicle_env):
    """One flight: a fresh ``sim-vehicle`` process (on the pad, level, facing north, as in
    training) and an ``aac-jax fly`` process; returns the flight's record."""
    number, name, goal, repeat, fly_extra, vehicle_extra = job
    folder = os.path.join(work, f"flight{number}")
    port = free_port()
    log = os.path.join(work, f"vehicle{number}.jsonl")
    # Both processes start at a lower priority and get the normal one back once they are in
    # their real-time loops (the vehicle's first event, the fly process's arming): a starting
    # pair compiles for seconds on every core it gets, and would starve flights in the air.
    vehicle = subprocess.Popen(
        subprocess_argv(
            "sim-vehicle",
            "--listen",
            f"udpout:127.0.0.1:{port}",
            "--signing-key",
            key,
            "--run",
            run,
            "--land-speed",
            "2.0",
            "--log",
            log,
            *vehicle_env,
            *vehicle_extra,
        ),
        stderr=open(os.path.join(work, f"vehicle{number}.stderr"), "w"),
        stdout=subprocess.PIPE,
        text=True,
        preexec_fn=_start_niced,
    )
    try:
        started = time.time()
        fly = subprocess.Popen(
            subprocess_argv(
                "fly",
                "--connect",
                f"udpin:127.0.0.1:{port}",
                "--signing-key",
                key,
                f"--goal={goal}",
                "--duration",
                str(duration),
                "--takeoff",
                str(takeoff),
                "--steady-window",
                str(window),
                "--out",
                folder,
                *fly_extra,
            ),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=_start_niced,
        )
        waiting = {'"event": "start"': vehicle.pid, '"event": "armed"': fly.pid}
        while waiting and fly.poll() is None:
            text = open(log).read() if os.path.isfile(log) else ""
            for mark in [m for m in waiting if m in text]:
                _renice(waiting.pop(mark))
            time.sleep(0.1)
        _, fly_err = fly.communicate()
        vehicle.send_signal(signal.SIGTERM)
        out, _ = vehicle.communicate(timeout=30)
    finally:
        for p in (vehicle, locals().get("fly")):
            if p is not None and p.poll() is None:
                p.kill()
    proc = subprocess.CompletedProcess(fly.args, fly.returncode, "", fly_err)
    if proc.returncode != 0:
        raise SystemExit(
            f"{name}, goal {goal}: fly exited {proc.returncode}: {proc.stderr[-2000:]}\n"
            f"vehicle: {open(os.path.join(work, f'vehicle{number}.stderr')).read()[-2000:]}"
        )
    summary = read_json(os.path.join(folder, "flight.json"))
    vehicle_summary = json.loads(out.strip().splitlines()[-1])
    t, v = _trace(folder)
    goal_sim = frames.ned_to_sim(tuple(float(x) for x in goal.split(",")))
    return {
        "controller": name,
        "goal": goal,
        "repeat": repeat,
        "mavlink_steady_state_error": summary["steady_state_error"],
        "start_speed": float(np.linalg.norm(v[0])),
        "flight_seconds": summary["flight_seconds"],
        "wall_seconds": round(time.time() - started, 1),
        "messages": summary["messages"],
        "counts": summary["counts"],
        "vehicle_overruns": vehicle_summary["overruns"],
        "vehicle_worst_lag_offboard_s": vehicle_summary["worst_lag_offboard_s"],
        "trace": {"t": t[::4].round(3).tolist(), "v": v[::4].round(4).tolist()},
        "error_trace_max": float(np.max(np.linalg.norm(v - goal_sim, axis=1))),
    }


def summarise(flights: dict, records: list, goals: list, sims: dict) -> dict:
    """Per controller: the mean over goals of each goal's mean over repeats, its 95 % bootstrap
    interval over goals, the spread between repeats and between goals, and paired ratios to both
    vehicle loops."""
    from aac_jax.reports import stats

    per_goal = {
        name: np.array(
            [
                np.mean(
                    [r["mavlink_steady_state_error"] for r in records if r["controller"] == name and r["goal"] == g]
                )
                for g in goals
            ]
        )
        for name in flights
    }
    spread = {
        name: float(
            np.mean(
                [
                    np.std(
                        [
                            r["mavlink_steady_state_error"]
                            for r in records
                            if r["controller"] == name and r["goal"] == g
                        ],
                        ddof=1,
                    )
                    for g in goals
                ]
            )
        )
        if sum(r["controller"] == name and r["goal"] == goals[0] for r in records) > 1
        else None
        for name in flights
    }
    ratio = lambda a, b: np.mean(a, axis=-1) / np.mean(b, axis=-1)  # noqa: E731
    out = {}
    for name in flights:
        entry = {
            "per_goal": per_goal[name].round(5).tolist(),
            "mavlink_steady_state_error": float(np.mean(per_goal[name])),
            "interval": stats.bootstrap(stats.mean, per_goal[name]).as_dict(),
            "repeat_std": spread[name],
            "goal_std": float(np.std(per_goal[name], ddof=1)) if len(goals) > 1 else None,
        }
        if name in sims:
            entry["pure_sim_steady_state_error"] = float(np.mean(sims[name]))
            entry["pure_sim_interval"] = stats.bootstrap(stats.mean, sims[name]).as_dict()
        for loop, key in ((VEHICLE_LOOP, "x_vehicle_loop"), (MATCHED_LOOP, "x_matched_loop")):
            if loop in per_goal and name != loop:
                entry[key] = stats.bootstrap(ratio, per_goal[name], per_goal[loop]).as_dict()
        out[name] = entry
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class Args:
    """Fly a committed quadcopter actor over MAVLink, with and without advisers, against the vehicle's loops."""

    run: str
    """A quadcopter run directory."""
    cell: int = 0
    """Which actor of the run."""
    goal: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """north,east,down m/s (repeatable; default: --goals drawn)."""
    goals: int = 20
    """Goals drawn when no --goal is given."""
    goal_seed: int = 2026
    """Seed of the drawn goals."""
    goal_range: float = 0.6
    """Drawn north and east goals lie in +-this, m/s."""
    repeats: int = 2
    """Flights per goal and controller."""
    jobs: int = 3
    """Flights at once (each is two real-time processes)."""
    adviser: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """An evaluation adviser flown: KP,KI,KD[,T] or adaptive:... (repeatable; default 1.3,0.1,0.1)."""
    vehicle_env_set: Annotated[tuple[str, ...], tyro.conf.UseAppendAction] = ()
    """NAME=VALUE: a quadcopter config field of the simulated vehicle only (e.g. mass=0.65), repeatable."""
    no_vehicle_loop: bool = False
    """Skip the vehicle's own velocity loop."""
    no_matched_loop: bool = False
    """Skip the vehicle's velocity loop at the policy's rate on the telemetry the policy gets."""
    no_plain_policy: bool = False
    """Skip the policy without an adviser."""
    duration: float = 30.0
    """Seconds of OFFBOARD flight per flight."""
    window: float = 10.0
    """Steady-state window, s."""
    takeoff: float = 3.0
    """Climb this high before OFFBOARD (0: start on the ground)."""
    out: str = "results/deploy"
    """Output folder."""
    check: bool = False
    """Fly nothing: exit 1 unless <out>'s summary and FLIGHTS.md are what its records give."""


def regenerate(report: dict) -> tuple[dict, str]:
    """The summary and FLIGHTS.md a report's per-flight records and pure-sim errors give."""
    names = list(report["summary"])
    sims = {name: np.asarray(e, np.float64) for name, e in report["pure_sim"].items()}
    summary = summarise(names, report["records"], report["goals_ned"], sims)
    return summary, markdown({**report, "summary": summary}) + "\n"


def check(out: str) -> int:
    report = read_json(os.path.join(out, "flight_report.json"), "flight report")
    summary, text = regenerate(report)
    path = os.path.join(out, "FLIGHTS.md")
    same = json.loads(json.dumps(summary)) == report["summary"] and os.path.isfile(path) and open(path).read() == text
    print(f"{path} is current" if same else f"{path} or its summary differs from what its records give")
    return 0 if same else 1


def main(argv=None) -> int:
    args = parse_script(Args, argv, __doc__)
    if args.check:
        return check(args.out)
    if args.repeats < 1 or args.jobs < 1 or args.goals < 1:
        script_error("--repeats, --jobs and --goals must be >= 1")
    goals = args.goal or draw_goals(args.goals, args.goal_seed, args.goal_range)
    from aac_jax.advising.specs import format_spec, parse_spec

    try:
        specs = [parse_spec(a) for a in (args.adviser or ["1.3,0.1,0.1"])]
    except ValueError as err:
        script_error(str(err))
    from aac_jax.deploy import bridge

    policy_rate = bridge.FlyOptions.rate  # the bridge's control rate: one policy step per tick
    work = tempfile.mkdtemp(prefix="fly_report_")
    key = os.path.join(work, "key")
    with open(key, "wb") as f:
        f.write(os.urandom(32))
    flights, advisers = {}, {"policy, no adviser": None}
    if not args.no_plain_policy:
        flights["policy, no adviser"] = (["--run", args.run, "--cell", str(args.cell)], [])
    for spec in specs:
        name = f"policy + adviser {spec.label}"
        flights[name] = (["--run", args.run, "--cell", str(args.cell), "--eval-adviser", format_spec(spec)], [])
        advisers[name] = spec
    if not args.no_vehicle_loop:
        flights[VEHICLE_LOOP] = (["--mode", "velocity", "--run", args.run], [])
    if not args.no_matched_loop:
        flights[MATCHED_LOOP] = (
            ["--mode", "velocity", "--run", args.run],
            ["--velocity-loop-rate", f"{policy_rate:g}", "--velocity-from-telemetry"],
        )
    vehicle_env = [f"--env-set={kv}" for kv in args.vehicle_env_set]
    # goal-major order with the controllers interleaved, so that a drift of the machine's load
    # during the run falls on every controller alike
    jobs = [
        (number, name, goal, repeat, *flights[name])
        for number, (goal, repeat, name) in enumerate(
            (g, r, n) for g in goals for r in range(args.repeats) for n in flights
        )
    ]
    records = []
    started = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        futures = [
            pool.submit(_fly, job, args.run, key, work, args.duration, args.window, args.takeoff, vehicle_env)
            for job in jobs
        ]
        for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
            r = future.result()
            records.append(r)
            print(
                f"[{done}/{len(jobs)}] goal {r['goal']} #{r['repeat']}, {r['controller']}: MAVLink steady-state "
                f"|v - g| {r['mavlink_steady_state_error']:.4f} m/s (late iterations {r['vehicle_overruns']})",
                flush=True,
            )
    flights_wall_s = time.perf_counter() - started
    records.sort(key=lambda r: (goals.index(r["goal"]), r["repeat"], list(flights).index(r["controller"])))
    for r in records[len(flights) :]:  # traces only for the first goal's first repeat (the figure)
        r.pop("trace")
    # only now, after the flights: configuring this process's CPU backend earlier leaks its XLA
    # flags and CPU affinity into the fly and sim-vehicle processes, whose compiles then stall the
    # real-time link (seen as "no heartbeat from the vehicle"); they configure themselves
    cpu_backend.configure()
    sims, sim_traces = {}, {}
    for name, spec in advisers.items():
        if name not in flights:
            continue
        flight_policy = policy_lib.load_policy(args.run, args.cell, spec)
        errors = []
        for i, goal in enumerate(goals):
            goal_sim = frames.ned_to_sim(tuple(float(v) for v in goal.split(",")))
            v = flight_policy.simulate(goal_sim, args.duration, start="hover")
            t = np.arange(1, len(v) + 1) * flight_policy.env.dt
            errors.append(policy_lib.steady_state_error(t, v, goal_sim, args.window))
            if i == 0:
                sim_traces[name] = {"t": t[::4].round(3).tolist(), "v": v[::4].round(4).tolist()}
        sims[name] = np.array(errors)
        print(f"{name}: pure sim steady-state |v - g| {np.mean(errors):.4f} m/s (mean of {len(goals)} goals)")
    summary = summarise(flights, records, goals, sims)
    start_speeds = np.array([r["start_speed"] for r in records])
    report = {
        "run": args.run,
        "cell": args.cell,
        "goals_ned": goals,
        "goal_draw": None
        if args.goal
        else {
            "count": args.goals,
            "seed": args.goal_seed,
            "north_east_range": args.goal_range,
            "down_range": list(DOWN_GOALS),
        },
        "repeats": args.repeats,
        "duration_s": args.duration,
        "window_s": args.window,
        "takeoff_m": args.takeoff,
        "policy_rate_hz": policy_rate,
        "pure_sim_start": "hover",
        "flight_start_speed": {"mean": float(start_speeds.mean()), "max": float(start_speeds.max())},
        "vehicle_env_set": args.vehicle_env_set,
        "jobs": args.jobs,
        "flights_wall_s": round(flights_wall_s, 1),
        "records": records,
        "pure_sim": {name: e.tolist() for name, e in sims.items()},
        "summary": summary,
        "mean_over_goals": {
            name: {k: m[k] for k in m if k.endswith("steady_state_error")} for name, m in summary.items()
        },
        "command": "python experiments/fly_report.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    os.makedirs(args.out, exist_ok=True)
    write_json(os.path.join(args.out, "flight_report.json"), report, indent=1)
    write_text(os.path.join(args.out, "FLIGHTS.md"), markdown(report) + "\n")
    first = [r for r in records if r["goal"] == goals[0] and r["repeat"] == 0]
    _plot(
        os.path.join(args.out, "flights.png"),
        {
            r["controller"]: {
                **r,
                **({"pure_sim_trace": sim_traces[r["controller"]]} if r["controller"] in sim_traces else {}),
            }
            for r in first
        },
        frames.ned_to_sim(tuple(float(v) for v in goals[0].split(","))),
    )
    print(f"wrote {args.out}/flight_report.json, FLIGHTS.md, flights.png")
    return 0


def _interval(i: dict, digits: int = 4) -> str:
    return interval_text(i, f".{digits}f")


def markdown(report: dict) -> str:
    goals, summary = report["goals_ned"], report["summary"]
    flights = list(summary)
    draw = report["goal_draw"]
    where = (
        f"{len(goals)} goals drawn with seed {draw['seed']} (north and east uniform in +-{draw['north_east_range']:g} m/s, "
        f"down in [{draw['down_range'][0]:g}, {draw['down_range'][1]:g}])"
        if draw
        else f"{len(goals)} given goals"
    )
    lines = [
        "# Flights over MAVLink against the loopback vehicle\n",
        f"Run `{report['run']}`, cell {report['cell']}. Each flight: `aac-jax fly` and `aac-jax sim-vehicle` as separate "
        f"processes, MAVLink 2 signed, over UDP on 127.0.0.1, in real time, a fresh vehicle per flight; {where}, "
        f"{'one flight' if report['repeats'] == 1 else str(report['repeats']) + ' flights'} of each controller per goal; {report['duration_s']:g} s of OFFBOARD flight "
        f"starting in a hover at {report['takeoff_m']:g} m (measured speed at the start of OFFBOARD: mean "
        f"{report['flight_start_speed']['mean']:.3f} m/s, at most {report['flight_start_speed']['max']:.3f} m/s). "
        f"The pure sim flies the same policy from a hover too (level, still, rotors carrying the weight). "
        f"Steady-state error = mean |v - g| over the last {report['window_s']:g} s. Simulated vehicle: "
        f"{', '.join(report['vehicle_env_set']) or 'the constants the policy was trained on'}.\n",
        f"The two baselines: `{VEHICLE_LOOP}` is PX4's velocity loop as the vehicle runs it, every 5 ms physics "
        f"chunk on the true velocity; `{MATCHED_LOOP}` is the same loop and gains at the policy's "
        f"{report['policy_rate_hz']:g} Hz, its output held between updates as the policy's setpoints are, reading the "
        "velocity from the LOCAL_POSITION_NED the vehicle sends (`sim-vehicle --velocity-loop-rate "
        f"{report['policy_rate_hz']:g} --velocity-from-telemetry`): like for like with the policy.\n",
        f"Intervals: 95 % percentile bootstrap over the {len(goals)} goals of each goal's mean over its repeats "
        "(`aac_jax.reports.stats`); the ratios are paired by goal (ratio of the means).\n",
        f"Command: `{report['command']}`\n",
        "| controller | over MAVLink, mean [95 % CI] (m/s) | spread between repeats (std, m/s) | spread between goals (std, m/s) | pure sim, same policy [95 % CI] (m/s) | x the vehicle loop [95 % CI] | x the loop at the policy's rate [95 % CI] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, m in summary.items():
        cells = [
            _interval(m["interval"]),
            "one flight per goal" if m["repeat_std"] is None else f"{m['repeat_std']:.4f}",
            "" if m.get("goal_std") is None else f"{m['goal_std']:.4f}",
            _interval(m["pure_sim_interval"]) if "pure_sim_interval" in m else "",
            _interval(m["x_vehicle_loop"], 2) if "x_vehicle_loop" in m else "",
            _interval(m["x_matched_loop"], 2) if "x_matched_loop" in m else "",
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Per goal, mean over repeats (m/s):",
        "",
        "| goal (N, E, D) m/s | " + " | ".join(flights) + " |",
        "|---|" + "---:|" * len(flights),
    ]
    for i, goal in enumerate(goals):
        lines.append(f"| {goal} | " + " | ".join(f"{summary[n]['per_goal'][i]:.4f}" for n in flights) + " |")
    records = report["records"]
    lines += [
        "",
        f"Link health over all {len(records)} flights: malformed messages {sum(r['messages']['malformed'] for r in records)}, "
        f"unsigned rejected {sum(r['messages']['rejected_unsigned'] for r in records)}, stale holds "
        f"{sum(r['counts']['hold_stale'] for r in records)}, vehicle late iterations "
        f"{sum(r['vehicle_overruns'] for r in records)} (iterations of the vehicle's loop that found more than one "
        "physics chunk due and integrated them at once: its simulated time follows the wall clock, so a late "
        "iteration delays telemetry, it does not slow the simulated flight)"
        + (
            f"; the vehicle at most {1000 * max(lags):.1f} ms behind the wall clock in OFFBOARD."
            if (lags := [r["vehicle_worst_lag_offboard_s"] for r in records if "vehicle_worst_lag_offboard_s" in r])
            else "."
        ),
    ]
    return "\n".join(lines)


def _plot(path, results, goal_sim):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(9, 3 * len(results)), sharex=True, squeeze=False)
    axes = axes[:, 0]
    for ax, (name, r) in zip(axes, results.items()):
        t, v = np.array(r["trace"]["t"]), np.array(r["trace"]["v"])
        ax.plot(t, np.linalg.norm(v - goal_sim, axis=1), label="over MAVLink")
        if "pure_sim_trace" in r:
            ts, vs = np.array(r["pure_sim_trace"]["t"]), np.array(r["pure_sim_trace"]["v"])
            ax.plot(ts, np.linalg.norm(vs - goal_sim, axis=1), label="pure sim", alpha=0.7)
        ax.set_yscale("log")
        ax.set_ylabel("|v - g| (m/s)")
        ax.set_title(f"{name} (first goal)", fontsize=10)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("time in OFFBOARD (s)")
    save_figure(fig, path)


if __name__ == "__main__":
    sys.exit(main())
