"""The ``aac-jax fly`` and ``aac-jax sim-vehicle`` commands (flags as dataclass fields, see
:mod:`aac_jax.run.commands`)."""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import signal
import sys
from typing import TYPE_CHECKING, Annotated, Literal, Optional

import tyro

from aac_jax.errors import BadInput
from aac_jax.run import flags
from aac_jax.run.commands import CompiledCommand

if TYPE_CHECKING:  # pymavlink loads only when a MAVLink command runs
    from .vehicle_config import VehicleConfig


def parse_velocity(text: str) -> tuple:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(abs(v) < 1e6 for v in values):
        raise BadInput(f"--goal must be three finite numbers like 0.5,0,-0.2 (north,east,down m/s), got {text!r}")
    return values


Velocity = Annotated[
    tuple, flags.value_spec("VN,VE,VD", parse_velocity, tuple, lambda v: ",".join(f"{x:g}" for x in v))
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Fly(CompiledCommand):
    """Connect to a PX4 vehicle (or aac-jax sim-vehicle), stream setpoints, switch to OFFBOARD,
    arm, and fly the run's policy (with an optional evaluation adviser) to a commanded velocity;
    lands and disarms at the end or on Ctrl-C.  Writes flight.csv (every tick), flight.json
    (summary) and flight.png to --out.  Exit codes: 0 landed and disarmed, 2 bad input, 3
    telemetry stale (held, then landing), 4 link lost, 5 OFFBOARD/arming refused or left, 6
    landing not confirmed."""

    goal: Velocity
    """Commanded velocity, north,east,down in m/s (down < 0 climbs); write --goal=-0.4,0,0 when it
    starts with a minus."""
    run_dir: Annotated[Optional[str], tyro.conf.arg(name="run")] = None
    """A quadcopter run directory (aac-jax train, or runs/<sweep>/quadcopter)."""
    cell: flags.Int = 0
    """Which seed/cell of the run to fly, in [0, runs in the folder)."""
    connect: str = "udpin:127.0.0.1:14540"
    """Pymavlink address."""
    eval_adviser: Optional[flags.GainsFlag] = None
    """PID adviser in front of the policy (default none)."""
    mode: Literal["attitude", "velocity"] = "attitude"
    """attitude: the policy via SET_ATTITUDE_TARGET; velocity: the goal as a velocity setpoint
    (type_mask 3527), the vehicle's own loop as a baseline (no --run needed)."""
    variant: str = "paper"
    """Quadcopter variant for --mode velocity without --run."""
    duration: Optional[flags.PositiveFloat] = None
    """Seconds of OFFBOARD flight before landing (default: until Ctrl-C)."""
    takeoff: flags.FiniteFloat = 0.0
    """Metres to climb with the vehicle's own takeoff (MAV_CMD_NAV_TAKEOFF) before OFFBOARD, in [0, 100]; 0
    starts OFFBOARD on the ground."""
    signing_key: Optional[str] = None
    """Sign every message with this MAVLink 2 key FILE (32 bytes or 64 hex digits)."""
    out: Optional[str] = None
    """Flight log folder (default <run>/flights/<UTC time>)."""
    hover_thrust: Optional[flags.PositiveFloat] = None
    """The airframe's normalised hover thrust (default: the sim vehicle's, V_hover/V_max)."""
    speed: flags.PositiveFloat = 1.0
    """Simulated seconds per wall second; match sim-vehicle --speed."""
    stale_limit: flags.PositiveFloat = 0.5
    """Telemetry older than this many s is stale: hold."""
    hold_limit: flags.PositiveFloat = 2.0
    """Stale for longer than this many s: land and stop."""
    link_timeout: flags.PositiveFloat = 3.0
    """No heartbeat for this many s: link lost."""
    heartbeat_timeout: flags.PositiveFloat = 10.0
    """Seconds to wait for the vehicle at the start."""
    land_timeout: flags.PositiveFloat = 60.0
    """Seconds to wait for the vehicle to land."""
    steady_window: flags.PositiveFloat = 3.0
    """Steady-state error: mean |v - goal| over the flight's last this many s."""

    def run(self) -> int:
        return fly(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimVehicle(CompiledCommand):
    """A PX4-like vehicle on MAVLink, to test aac-jax fly against (no PX4 simulator can be
    installed here).  It behaves as PX4 does towards an offboard computer (heartbeat,
    COMMAND_ACK, OFFBOARD rules, arming, offboard-loss failsafe, telemetry at PX4's onboard
    rates, signing), flown in real time (or --speed times faster) by the quadcopter env's
    physics and inner controller.  Runs until Ctrl-C/SIGTERM or --duration."""

    listen: str = "udpout:127.0.0.1:14540"
    """Pymavlink address to talk on."""
    variant: str = "paper"
    """Quadcopter variant."""
    run_dir: Annotated[Optional[str], tyro.conf.arg(name="run")] = None
    """Take the env (variant and constants) from this run instead."""
    signing_key: Optional[str] = None
    """Accept only messages signed with this key FILE, and sign its own."""
    speed: flags.PositiveFloat = 1.0
    """Simulated seconds per wall second."""
    duration: Optional[flags.PositiveFloat] = None
    """Wall seconds to run (default: until stopped)."""
    land_speed: flags.PositiveFloat = 0.7
    """AUTO.LAND descent speed, m/s."""
    offboard_loss_timeout: flags.PositiveFloat = 1.0
    """No setpoint for this many s in OFFBOARD: failsafe landing (PX4's COM_OF_LOSS_T)."""
    velocity_loop_rate: Optional[flags.PositiveFloat] = None
    """Run the OFFBOARD velocity loop at this many Hz, its output held in between, as a policy's
    setpoints are (default: every 5 ms physics chunk, as PX4's fast loop)."""
    velocity_from_telemetry: bool = False
    """The velocity loop reads the LOCAL_POSITION_NED velocity it sends (what an offboard policy
    sees), not the true state. With --velocity-loop-rate 20: the like-for-like baseline."""
    log: Optional[str] = None
    """Write the vehicle's events as JSON lines to this file (streamed as they happen)."""
    overwrite: bool = False
    """Replace an existing --log file that aac-jax did not write."""
    env_set: Annotated[tuple[flags.NameValue, ...], tyro.conf.UseAppendAction] = ()
    """Change a quadcopter config field of the simulated vehicle only, e.g. mass=0.65 (a vehicle
    heavier than the policy was trained on); repeat for more."""

    def run(self) -> int:
        return sim_vehicle(self)


def _env_of(run_dir, variant, env_set=()):
    from aac_jax import envs
    from aac_jax.run import checkpoint

    if run_dir is not None:
        config = checkpoint.load_config(run_dir)
        env = envs.make(config.env, variant=config.variant, **{**dict(config.env_overrides), **dict(env_set)})
    else:
        env = envs.make("quadcopter", variant=variant, **dict(env_set))
    if env.name != "quadcopter":
        raise BadInput(f"the MAVLink tools fly the quadcopter; {run_dir!r} is a {env.name} run")
    return env


def fly(args: Fly) -> int:
    from . import bridge, link, policy
    from . import options as options_lib

    if not 0 <= args.takeoff <= 100:
        raise BadInput(f"--takeoff must be in [0, 100] m, got {args.takeoff:g}")
    if args.mode == "attitude" and args.run_dir is None:
        raise BadInput("--mode attitude flies a policy: pass --run")
    if args.cell < 0 or (args.cell and args.run_dir is None):
        raise BadInput(
            f"--cell must be in [0, runs in --run), got {args.cell}" + ("" if args.run_dir else " without --run")
        )
    link.check_address(args.connect, "--connect")  # before the flight folder is made
    from .flight_log import check_folder

    if args.out is not None:
        check_folder(args.out)  # before the policy is loaded and anything flies
    key = link.read_signing_key(args.signing_key) if args.signing_key else None
    if args.run_dir is not None:
        flight_policy = policy.load_policy(args.run_dir, args.cell, args.eval_adviser)
        env = flight_policy.env
    else:
        flight_policy, env = None, _env_of(None, args.variant)
    stamp = datetime.datetime.now(datetime.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = check_folder(args.out or os.path.join(args.run_dir or "flights", "flights" if args.run_dir else "", stamp))
    same_name = ("mode", "duration", "hover_thrust", "speed", "takeoff", "stale_limit", "hold_limit", "link_timeout")
    same_name += ("heartbeat_timeout", "land_timeout", "steady_window")
    options = options_lib.FlyOptions(goal_ned=args.goal, **{name: getattr(args, name) for name in same_name})
    code, summary = bridge.fly(args.connect, options, env, flight_policy, out, key)
    sse = summary["steady_state_error"]
    sse_text = "none (no flight)" if sse is None else f"{sse:.4g} m/s"
    print(
        f"flight {'ended' if code == 0 else 'stopped'}: {summary['message']}; {summary['flight_seconds']:.1f} s "
        f"in OFFBOARD, steady-state |v - goal| {sse_text} over the last {args.steady_window:g} s; "
        f"messages malformed {summary['messages']['malformed']}, unsigned rejected "
        f"{summary['messages']['rejected_unsigned']}; holds (stale {summary['counts']['hold_stale']}, "
        f"NaN {summary['counts']['hold_nan']}), clipped {summary['counts']['clipped']}"
    )
    written = [name for name in ("flight.csv", "flight.json", "flight.png") if os.path.isfile(os.path.join(out, name))]
    print(f"wrote {', '.join(os.path.join(out, name) for name in written)}")
    if code != 0:
        print(f"aac-jax fly: {summary['message']}", file=sys.stderr)
    return code


def sim_vehicle(args: SimVehicle) -> int:
    from aac_jax import files

    from . import link, vehicle

    link.check_address(args.listen, "--listen")
    log = files.file_target(args.log, args.overwrite, "--log") if args.log else None
    key = link.read_signing_key(args.signing_key) if args.signing_key else None
    env = _env_of(args.run_dir, args.variant, args.env_set)
    config = vehicle.VehicleConfig(
        speed=args.speed,
        land_speed=args.land_speed,
        offboard_loss_timeout=args.offboard_loss_timeout,
        velocity_loop_period=None if args.velocity_loop_rate is None else 1.0 / args.velocity_loop_rate,
        velocity_from_telemetry=args.velocity_from_telemetry,
    )
    summary = run_vehicle(args.listen, env, config, key, args.duration, log)
    print(json.dumps(summary))
    return 0


VEHICLE_NICE = -20
"""The scheduling priority the vehicle asks for: a real autopilot runs on its own processor, so a
busy companion computer never slows its clock; on a shared machine a higher priority stands in."""


def raise_priority() -> str:
    """Ask the OS for :data:`VEHICLE_NICE` for every thread of this process (Linux keeps a nice
    value per thread, and XLA computes on threads of its own), where that is allowed (root, or
    CAP_SYS_NICE); says what was granted. Not a real-time class: a spinning worker thread of
    XLA's at a real-time priority could starve the very bridge it serves."""
    tasks = [int(t) for t in os.listdir("/proc/self/task")] if os.path.isdir("/proc/self/task") else [0]
    try:
        for tid in tasks:
            os.setpriority(os.PRIO_PROCESS, tid, VEHICLE_NICE)
        return f"nice {os.getpriority(os.PRIO_PROCESS, 0)}"
    except (OSError, AttributeError):
        return "ordinary priority (a higher one was not granted)"


def run_vehicle(
    listen: str,
    env,
    config: VehicleConfig,
    signing_key: Optional[bytes] = None,
    duration: Optional[float] = None,
    log_path: Optional[str] = None,
) -> dict:
    """Open ``listen``, fly until SIGINT/SIGTERM (or ``duration`` s), return the summary."""
    from . import link as link_lib
    from . import vehicle as vehicle_lib

    priority = raise_priority()
    counters = link_lib.Counters()
    conn = link_lib.connect(listen, vehicle_lib.SYSTEM_ID, vehicle_lib.COMPONENT_ID, signing_key, counters)
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(True))
    events = open(log_path, "w") if log_path else None
    if events is not None:  # the first line says who wrote the log (files.is_our_file reads it)
        from aac_jax.files import FILE_SIGNATURE

        events.write(json.dumps({"t": 0.0, "event": "log", FILE_SIGNATURE: "aac-jax sim-vehicle events"}) + "\n")
    try:
        vehicle = vehicle_lib.SimVehicle(env, conn, counters, config, events)
        vehicle.warm_up()
        local_port = None
        if listen.startswith("udpout:"):  # bind now, so the event log can say where it listens
            conn.port.bind(("", 0))
            local_port = conn.port.getsockname()[1]
        vehicle.event(
            "start", listen=listen, local_port=local_port, signing=signing_key is not None, speed=config.speed
        )
        print(
            f"sim-vehicle: {env.name} ({env.config.variant}) on {listen}, signing "
            f"{'on' if signing_key else 'off'}, speed x{config.speed:g}, {priority}",
            file=sys.stderr,
            flush=True,
        )
        import gc

        gc.collect()
        gc.freeze()  # the compiled programs and the env stay alive: no collection walks them mid-flight
        vehicle.run(duration, stop=lambda: bool(stopping))
        vehicle.event("stop", **vehicle.summary(), priority=priority)
    finally:
        if events is not None:
            events.close()
        conn.close()
    return {**vehicle.summary(), "priority": priority}
