"""Fly a trained quadcopter policy over MAVLink against the loopback vehicle, with and without
an adviser, and the vehicle's own velocity loop as a baseline; compare each with the same
policy in the pure simulator. Writes <out>/flight_report.json, FLIGHTS.md and flights.png.

    python experiments/fly_report.py --run runs/paper/quadcopter --cell 17

Each flight is a real `aac-jax sim-vehicle` process and a real `aac-jax fly` process talking
MAVLink 2 (signed) over UDP on 127.0.0.1, in real time.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

from aac_jax.deploy import frames
from aac_jax.deploy import policy as policy_lib
from aac_jax.xla import cpu_backend


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cli(*args):
    return [sys.executable, "-m", "aac_jax.cli", *args]


def _trace(folder):
    rows = [r for r in csv.DictReader(open(os.path.join(folder, "flight.csv"))) if r["phase"] == "flight"]
    t = np.array([float(r["t"]) for r in rows])
    v = np.array([[float(r[f"achieved_{a}"]) for a in "xyz"] for r in rows])
    return t - t[0], v


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True, help="a quadcopter run directory")
    parser.add_argument("--cell", type=int, default=0)
    parser.add_argument(
        "--goal", action="append", default=None, help="north,east,down m/s (repeatable; default three goals)"
    )
    parser.add_argument(
        "--adviser",
        action="append",
        default=None,
        help="an evaluation adviser flown: KP,KI,KD[,T] or adaptive:... (repeatable; default 1.3,0.1,0.1)",
    )
    parser.add_argument(
        "--vehicle-env-set",
        action="append",
        default=[],
        help="NAME=VALUE: a quadcopter config field of the simulated vehicle only (e.g. mass=0.65), repeatable",
    )
    parser.add_argument("--no-vehicle-loop", action="store_true", help="skip the vehicle's own velocity loop")
    parser.add_argument("--no-plain-policy", action="store_true", help="skip the policy without an adviser")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of OFFBOARD flight per flight")
    parser.add_argument("--window", type=float, default=10.0, help="steady-state window, s")
    parser.add_argument(
        "--takeoff", type=float, default=3.0, help="climb this high before OFFBOARD (0: start on the ground)"
    )
    parser.add_argument("--out", default="results/deploy")
    args = parser.parse_args(argv)
    goals = args.goal or ["0.5,-0.3,-0.2", "-0.4,0.4,0.0", "0.0,0.3,-0.4"]
    from aac_jax.core.gains import format_spec, parse_spec

    try:
        specs = [parse_spec(a) for a in (args.adviser or ["1.3,0.1,0.1"])]
    except ValueError as err:
        parser.error(str(err))
    work = tempfile.mkdtemp(prefix="fly_report_")
    key = os.path.join(work, "key")
    with open(key, "wb") as f:
        f.write(os.urandom(32))
    flights, advisers = {}, {"policy, no adviser": None}
    if not args.no_plain_policy:
        flights["policy, no adviser"] = ["--run", args.run, "--cell", str(args.cell)]
    for spec in specs:
        name = f"policy + adviser {spec.label}"
        flights[name] = ["--run", args.run, "--cell", str(args.cell), "--eval-adviser", format_spec(spec)]
        advisers[name] = spec
    if not args.no_vehicle_loop:
        flights["vehicle velocity loop (type_mask 3527)"] = ["--mode", "velocity", "--run", args.run]
    vehicle_env = [f"--env-set={kv}" for kv in args.vehicle_env_set]
    results = {}
    vehicle = None
    try:
        for goal in goals:
            results[goal] = {}
            for name, extra in flights.items():
                number = sum(len(r) for r in results.values())
                folder = os.path.join(work, f"flight{number}")
                # a fresh vehicle for every flight: on the pad, level, facing north (yaw 0, as in training)
                port = _port()
                vehicle = subprocess.Popen(
                    _cli(
                        "sim-vehicle",
                        "--listen",
                        f"udpout:127.0.0.1:{port}",
                        "--signing-key",
                        key,
                        "--run",
                        args.run,
                        "--land-speed",
                        "2.0",
                        "--log",
                        os.path.join(work, f"vehicle{number}.jsonl"),
                        *vehicle_env,
                    ),
                    stderr=subprocess.DEVNULL,
                    stdout=subprocess.PIPE,
                    text=True,
                )
                started = time.time()
                proc = subprocess.run(
                    _cli(
                        "fly",
                        "--connect",
                        f"udpin:127.0.0.1:{port}",
                        "--signing-key",
                        key,
                        f"--goal={goal}",
                        "--duration",
                        str(args.duration),
                        "--takeoff",
                        str(args.takeoff),
                        "--steady-window",
                        str(args.window),
                        "--out",
                        folder,
                        *extra,
                    ),
                    capture_output=True,
                    text=True,
                )
                if proc.returncode != 0:
                    raise SystemExit(f"{name}, goal {goal}: fly exited {proc.returncode}: {proc.stderr[-2000:]}")
                summary = json.load(open(os.path.join(folder, "flight.json")))
                t, v = _trace(folder)
                results[goal][name] = {
                    "mavlink_steady_state_error": summary["steady_state_error"],
                    "mavlink_final_velocity_sim": summary["final_velocity_sim"],
                    "flight_seconds": summary["flight_seconds"],
                    "wall_seconds": round(time.time() - started, 1),
                    "messages": summary["messages"],
                    "counts": summary["counts"],
                    "trace": {"t": t[::4].round(3).tolist(), "v": v[::4].round(4).tolist()},
                }
                print(
                    f"goal {goal}, {name}: MAVLink steady-state |v - g| {summary['steady_state_error']:.4f} m/s",
                    flush=True,
                )
                vehicle.send_signal(signal.SIGTERM)
                vehicle.wait(timeout=30)
    finally:
        if vehicle is not None and vehicle.poll() is None:
            vehicle.kill()
    # only now, after the flights: configuring this process's CPU backend earlier leaks its XLA
    # flags and CPU affinity into the fly and sim-vehicle processes, whose compiles then stall the
    # real-time link (seen as "no heartbeat from the vehicle"); they configure themselves
    cpu_backend.configure()
    for goal in goals:
        goal_sim = frames.ned_to_sim(tuple(float(v) for v in goal.split(",")))
        for name in flights:
            if name not in advisers:
                continue
            gains_used = advisers[name]
            flight_policy = policy_lib.load_policy(args.run, args.cell, gains_used)
            v = flight_policy.simulate(goal_sim, args.duration)
            t = np.arange(1, len(v) + 1) * flight_policy.env.dt
            r = results[goal][name]
            r["pure_sim_steady_state_error"] = policy_lib.steady_state_error(t, v, goal_sim, args.window)
            r["pure_sim_trace"] = {"t": t[::4].round(3).tolist(), "v": v[::4].round(4).tolist()}
            print(f"goal {goal}, {name}: pure sim steady-state |v - g| {r['pure_sim_steady_state_error']:.4f} m/s")
    os.makedirs(args.out, exist_ok=True)
    mean = {
        name: {
            k: float(np.mean([results[g][name][k] for g in goals]))
            for k in ("mavlink_steady_state_error", "pure_sim_steady_state_error")
            if k in results[goals[0]][name]
        }
        for name in flights
    }
    report = {
        "run": args.run,
        "cell": args.cell,
        "goals_ned": goals,
        "duration_s": args.duration,
        "window_s": args.window,
        "takeoff_m": args.takeoff,
        "vehicle_env_set": args.vehicle_env_set,
        "flights": results,
        "mean_over_goals": mean,
        "command": "python experiments/fly_report.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    with open(os.path.join(args.out, "flight_report.json"), "w") as f:
        json.dump(report, f, indent=1)
    lines = [
        "# Flights over MAVLink against the loopback vehicle\n",
        f"Run `{args.run}`, cell {args.cell}. Each flight: `aac-jax fly` and `aac-jax sim-vehicle` as separate "
        f"processes, MAVLink 2 signed, over UDP on 127.0.0.1, in real time, a fresh vehicle per flight (level, facing north); {args.duration:g} s of OFFBOARD flight "
        f"starting in a hover at {args.takeoff:g} m (0: on the ground). The pure sim flies the same policy from rest. "
        f"Steady-state error = mean |v - g| over the last {args.window:g} s. Simulated vehicle: "
        f"{', '.join(args.vehicle_env_set) or 'the constants the policy was trained on'}.\n",
        f"Command: `{report['command']}`\n",
        "| goal (N, E, D) m/s | flight | over MAVLink (m/s) | pure sim, same policy (m/s) | malformed / rejected msgs |",
        "|---|---|---:|---:|---:|",
    ]
    for goal in goals:
        for name, r in results[goal].items():
            sim = r.get("pure_sim_steady_state_error")
            lines.append(
                f"| {goal} | {name} | {r['mavlink_steady_state_error']:.4f} | "
                f"{'' if sim is None else f'{sim:.4f}'} | "
                f"{r['messages']['malformed']} / {r['messages']['rejected_unsigned']} |"
            )
    for name, m in mean.items():
        sim = m.get("pure_sim_steady_state_error")
        lines.append(
            f"| **mean of {len(goals)}** | {name} | **{m['mavlink_steady_state_error']:.4f}** | "
            f"{'' if sim is None else f'**{sim:.4f}**'} | |"
        )
    with open(os.path.join(args.out, "FLIGHTS.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    _plot(
        os.path.join(args.out, "flights.png"),
        results[goals[0]],
        frames.ned_to_sim(tuple(float(v) for v in goals[0].split(","))),
    )
    print(f"wrote {args.out}/flight_report.json, FLIGHTS.md, flights.png")
    return 0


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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
