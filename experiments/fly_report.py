"""Fly a trained quadcopter policy over MAVLink against the loopback vehicle, with and without
an adviser, and the vehicle's own velocity loop as a baseline; compare each with the same
policy in the pure simulator. Writes <out>/flight_report.json, FLIGHTS.md and flights.png.

    python experiments/fly_report.py --run runs/paper/quadcopter --cell 17 --goal 0.5,-0.3,-0.2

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
    parser.add_argument("--goal", default="0.5,-0.3,-0.2", help="north,east,down m/s")
    parser.add_argument("--adviser", default="1.3,0.1,0.1", help="the evaluation adviser flown")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of OFFBOARD flight per flight")
    parser.add_argument("--window", type=float, default=10.0, help="steady-state window, s")
    parser.add_argument("--takeoff", type=float, default=3.0,
                        help="climb this high before OFFBOARD (0: start on the ground)")
    parser.add_argument("--out", default="results/deploy")
    args = parser.parse_args(argv)
    goal_ned = tuple(float(v) for v in args.goal.split(","))
    goal_sim = frames.ned_to_sim(goal_ned)
    gains = tuple(float(v) for v in args.adviser.split(","))
    work = tempfile.mkdtemp(prefix="fly_report_")
    key = os.path.join(work, "key")
    with open(key, "wb") as f:
        f.write(os.urandom(32))
    port = _port()
    vehicle = subprocess.Popen(_cli("sim-vehicle", "--listen", f"udpout:127.0.0.1:{port}", "--signing-key", key,
                                    "--run", args.run, "--land-speed", "2.0", "--log", os.path.join(work, "vehicle.jsonl")),
                               stderr=subprocess.DEVNULL, stdout=subprocess.PIPE, text=True)
    flights = {"policy, no adviser": ["--run", args.run, "--cell", str(args.cell)],
               f"policy + adviser PID{gains}": ["--run", args.run, "--cell", str(args.cell), "--eval-adviser", args.adviser],
               "vehicle velocity loop (type_mask 3527)": ["--mode", "velocity", "--run", args.run]}
    results = {}
    try:
        for name, extra in flights.items():
            folder = os.path.join(work, name.split()[0] + str(len(results)))
            started = time.time()
            proc = subprocess.run(_cli("fly", "--connect", f"udpin:127.0.0.1:{port}", "--signing-key", key,
                                       "--goal", args.goal, "--duration", str(args.duration), "--takeoff", str(args.takeoff), "--steady-window",
                                       str(args.window), "--out", folder, *extra), capture_output=True, text=True)
            if proc.returncode != 0:
                raise SystemExit(f"{name}: fly exited {proc.returncode}: {proc.stderr[-2000:]}")
            summary = json.load(open(os.path.join(folder, "flight.json")))
            t, v = _trace(folder)
            results[name] = {"mavlink_steady_state_error": summary["steady_state_error"],
                             "mavlink_final_velocity_sim": summary["final_velocity_sim"],
                             "flight_seconds": summary["flight_seconds"], "wall_seconds": round(time.time() - started, 1),
                             "messages": summary["messages"], "counts": summary["counts"],
                             "trace": {"t": t[::4].round(3).tolist(), "v": v[::4].round(4).tolist()}}
            print(f"{name}: MAVLink steady-state |v - g| {summary['steady_state_error']:.4f} m/s", flush=True)
    finally:
        vehicle.send_signal(signal.SIGTERM)
        vehicle.wait(timeout=30)
    for name, gains_used in (("policy, no adviser", None), (f"policy + adviser PID{gains}", gains)):
        flight_policy = policy_lib.load_policy(args.run, args.cell, gains_used)
        v = flight_policy.simulate(goal_sim, args.duration)
        t = np.arange(1, len(v) + 1) * flight_policy.env.dt
        results[name]["pure_sim_steady_state_error"] = policy_lib.steady_state_error(t, v, goal_sim, args.window)
        results[name]["pure_sim_trace"] = {"t": t[::4].round(3).tolist(), "v": v[::4].round(4).tolist()}
        print(f"{name}: pure sim steady-state |v - g| {results[name]['pure_sim_steady_state_error']:.4f} m/s")
    os.makedirs(args.out, exist_ok=True)
    report = {"run": args.run, "cell": args.cell, "goal_ned": goal_ned, "goal_sim": goal_sim.tolist(),
              "duration_s": args.duration, "window_s": args.window, "flights": results,
              "command": "python experiments/fly_report.py " + " ".join(argv if argv is not None else sys.argv[1:])}
    with open(os.path.join(args.out, "flight_report.json"), "w") as f:
        json.dump(report, f, indent=1)
    lines = [f"# Flights over MAVLink against the loopback vehicle\n",
             f"Run `{args.run}`, cell {args.cell}; goal (N, E, D) = {goal_ned} m/s; {args.duration:g} s of OFFBOARD "
             f"flight each, starting in a hover at {args.takeoff:g} m (0: on the ground), the pure sim from rest; steady-state error = mean |v - g| over the last {args.window:g} s.\n",
             f"Command: `{report['command']}`\n",
             "| flight | MAVLink steady-state error (m/s) | pure sim, same policy (m/s) | malformed / rejected msgs |",
             "|---|---:|---:|---:|"]
    for name, r in results.items():
        sim = r.get("pure_sim_steady_state_error")
        lines.append(f"| {name} | {r['mavlink_steady_state_error']:.4f} | {'' if sim is None else f'{sim:.4f}'} | "
                     f"{r['messages']['malformed']} / {r['messages']['rejected_unsigned']} |")
    with open(os.path.join(args.out, "FLIGHTS.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    _plot(os.path.join(args.out, "flights.png"), results, goal_sim)
    print(f"wrote {args.out}/flight_report.json, FLIGHTS.md, flights.png")
    return 0


def _plot(path, results, goal_sim):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(9, 3 * len(results)), sharex=True)
    for ax, (name, r) in zip(axes, results.items()):
        t, v = np.array(r["trace"]["t"]), np.array(r["trace"]["v"])
        ax.plot(t, np.linalg.norm(v - goal_sim, axis=1), label="over MAVLink")
        if "pure_sim_trace" in r:
            ts, vs = np.array(r["pure_sim_trace"]["t"]), np.array(r["pure_sim_trace"]["v"])
            ax.plot(ts, np.linalg.norm(vs - goal_sim, axis=1), label="pure sim", alpha=0.7)
        ax.set_yscale("log")
        ax.set_ylabel("|v - g| (m/s)")
        ax.set_title(name, fontsize=10)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("time in OFFBOARD (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
