"""The ``aac-jax fly`` and ``aac-jax sim-vehicle`` command lines."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys

SIM_VEHICLE_HELP = (
    "a PX4-like vehicle on MAVLink, flown by the project's quadcopter model, to test "
    "`aac-jax fly` against (no PX4 simulator can be installed here)"
)


def _triple(text: str):
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(abs(v) < 1e6 for v in values):
        raise argparse.ArgumentTypeError(
            f"--goal must be three finite numbers like 0.5,0,-0.2 (north,east,down m/s), got {text!r}"
        )
    return values


def add_parsers(sub, gains_type, positive_float) -> None:
    fly = sub.add_parser(
        "fly",
        help="fly a trained quadcopter policy over MAVLink (PX4 OFFBOARD)",
        description="Connect to a PX4 vehicle (or aac-jax sim-vehicle), stream setpoints, switch to OFFBOARD, "
        "arm, and fly the run's policy (with an optional evaluation adviser) to a commanded velocity; "
        "lands and disarms at the end or on Ctrl-C. Writes flight.csv (every tick), flight.json "
        "(summary) and flight.png to --out. Exit codes: 0 landed and disarmed, 2 bad input, "
        "3 telemetry stale (held, then landing), 4 link lost, 5 OFFBOARD/arming refused or "
        "left, 6 landing not confirmed.",
    )
    fly.add_argument(
        "--run", default=None, help="a quadcopter run directory (aac-jax train, or runs/<sweep>/quadcopter)"
    )
    fly.add_argument("--cell", type=int, default=0, help="which seed/cell of the run to fly (default 0)")
    fly.add_argument(
        "--connect", default="udpin:127.0.0.1:14540", help="pymavlink address (default udpin:127.0.0.1:14540)"
    )
    fly.add_argument(
        "--goal",
        type=_triple,
        required=True,
        metavar="VN,VE,VD",
        help="commanded velocity, north,east,down in m/s (down < 0 climbs); write --goal=-0.4,0,0 "
        "when it starts with a minus",
    )
    fly.add_argument(
        "--eval-adviser",
        type=gains_type,
        default=None,
        metavar="KP,KI,KD[,T]",
        help="PID adviser in front of the policy (default none)",
    )
    fly.add_argument(
        "--mode",
        choices=("attitude", "velocity"),
        default="attitude",
        help="attitude: the policy via SET_ATTITUDE_TARGET; velocity: the goal as a velocity "
        "setpoint (type_mask 3527), the vehicle's own loop as a baseline (no --run needed)",
    )
    fly.add_argument("--variant", default="paper", help="quadcopter variant for --mode velocity without --run")
    fly.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        help="seconds of OFFBOARD flight before landing (default: until Ctrl-C)",
    )
    fly.add_argument(
        "--takeoff",
        type=float,
        default=0.0,
        metavar="METRES",
        help="arm and climb this high with the vehicle's own takeoff (MAV_CMD_NAV_TAKEOFF) before "
        "OFFBOARD; 0 starts OFFBOARD on the ground (default 0)",
    )
    fly.add_argument(
        "--signing-key",
        default=None,
        metavar="FILE",
        help="sign every message with this MAVLink 2 key (32 bytes or 64 hex digits)",
    )
    fly.add_argument("--out", default=None, help="flight log folder (default <run>/flights/<UTC time>)")
    fly.add_argument(
        "--hover-thrust",
        type=positive_float,
        default=None,
        help="the airframe's normalised hover thrust (default: the sim vehicle's, V_hover/V_max)",
    )
    fly.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        help="simulated seconds per wall second; match sim-vehicle --speed (default 1)",
    )
    fly.add_argument(
        "--stale-limit",
        type=positive_float,
        default=0.5,
        help="telemetry older than this many s is stale: hold (default 0.5)",
    )
    fly.add_argument(
        "--hold-limit",
        type=positive_float,
        default=2.0,
        help="stale for longer than this many s: land and stop (default 2)",
    )
    fly.add_argument(
        "--link-timeout", type=positive_float, default=3.0, help="no heartbeat for this many s: link lost (default 3)"
    )
    fly.add_argument(
        "--heartbeat-timeout",
        type=positive_float,
        default=10.0,
        help="seconds to wait for the vehicle at the start (default 10)",
    )
    fly.add_argument(
        "--land-timeout", type=positive_float, default=60.0, help="seconds to wait for the vehicle to land (default 60)"
    )
    fly.add_argument(
        "--steady-window",
        type=positive_float,
        default=3.0,
        help="steady-state error: mean |v - goal| over the flight's last this many s (default 3)",
    )

    veh = sub.add_parser(
        "sim-vehicle",
        help=SIM_VEHICLE_HELP,
        description="Run a vehicle that behaves as PX4 does towards an offboard computer "
        "(heartbeat, COMMAND_ACK, OFFBOARD rules, arming, offboard-loss failsafe, "
        "telemetry at PX4's onboard rates, signing), flown in real time (or "
        "--speed times faster) by the quadcopter env's physics and inner controller. "
        "Runs until Ctrl-C/SIGTERM or --duration.",
    )
    veh.add_argument(
        "--listen",
        default="udpout:127.0.0.1:14540",
        help="pymavlink address to talk on (default udpout:127.0.0.1:14540)",
    )
    veh.add_argument("--variant", default="paper", help="quadcopter variant (default paper)")
    veh.add_argument("--run", default=None, help="take the env (variant and constants) from this run instead")
    veh.add_argument(
        "--signing-key",
        default=None,
        metavar="FILE",
        help="accept only messages signed with this key, and sign its own",
    )
    veh.add_argument("--speed", type=positive_float, default=1.0, help="simulated seconds per wall second (default 1)")
    veh.add_argument(
        "--duration", type=positive_float, default=None, help="wall seconds to run (default: until stopped)"
    )
    veh.add_argument(
        "--land-speed", type=positive_float, default=0.7, help="AUTO.LAND descent speed, m/s (default 0.7)"
    )
    veh.add_argument(
        "--offboard-loss-timeout",
        type=positive_float,
        default=1.0,
        help="no setpoint for this many s in OFFBOARD: failsafe landing (default 1, PX4's COM_OF_LOSS_T)",
    )
    veh.add_argument("--log", default=None, help="write the vehicle's events as JSON lines to this file")


def _env_of(run_dir, variant):
    from aac_jax import envs
    from aac_jax.run import checkpoint

    if run_dir is not None:
        config = checkpoint.load_config(run_dir)
        env = envs.make(config.env, variant=config.variant, **dict(config.env_overrides))
    else:
        env = envs.make("quadcopter", variant=variant)
    if env.name != "quadcopter":
        raise ValueError(f"the MAVLink tools fly the quadcopter; {run_dir!r} is a {env.name} run")
    return env


def cmd_fly(args) -> int:
    from . import bridge, link, policy

    if args.mode == "attitude" and args.run is None:
        raise ValueError("--mode attitude flies a policy: pass --run")
    key = link.read_signing_key(args.signing_key) if args.signing_key else None
    if args.run is not None:
        flight_policy = policy.load_policy(args.run, args.cell, args.eval_adviser)
        env = flight_policy.env
    else:
        flight_policy, env = None, _env_of(None, args.variant)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = args.out or os.path.join(args.run or "flights", "flights" if args.run else "", stamp)
    options = bridge.FlyOptions(
        goal_ned=args.goal,
        mode=args.mode,
        duration=args.duration,
        hover_thrust=args.hover_thrust,
        speed=args.speed,
        takeoff=args.takeoff,
        stale_limit=args.stale_limit,
        hold_limit=args.hold_limit,
        link_timeout=args.link_timeout,
        heartbeat_timeout=args.heartbeat_timeout,
        land_timeout=args.land_timeout,
        steady_window=args.steady_window,
    )
    code, summary = bridge.fly(args.connect, options, env, flight_policy, out, key)
    sse = summary["steady_state_error"]
    print(
        f"flight {'ended' if code == 0 else 'stopped'}: {summary['message']}; {summary['flight_seconds']:.1f} s "
        f"in OFFBOARD, steady-state |v - goal| {sse:.4g} m/s over the last {args.steady_window:g} s; "
        f"messages malformed {summary['messages']['malformed']}, unsigned rejected "
        f"{summary['messages']['rejected_unsigned']}; holds (stale {summary['counts']['hold_stale']}, "
        f"NaN {summary['counts']['hold_nan']}), clipped {summary['counts']['clipped']}"
    )
    print(f"wrote {out}/flight.csv, flight.json, flight.png")
    if code != 0:
        print(f"aac-jax fly: {summary['message']}", file=sys.stderr)
    return code


def cmd_sim_vehicle(args) -> int:
    from . import link, vehicle

    key = link.read_signing_key(args.signing_key) if args.signing_key else None
    env = _env_of(args.run, args.variant)
    config = vehicle.VehicleConfig(
        speed=args.speed, land_speed=args.land_speed, offboard_loss_timeout=args.offboard_loss_timeout
    )
    summary = vehicle.run_vehicle(args.listen, env, config, key, args.duration, args.log)
    print(json.dumps(summary))
    return 0
