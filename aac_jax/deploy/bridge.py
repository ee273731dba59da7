"""``aac-jax fly``: fly a trained quadcopter policy over MAVLink in PX4's OFFBOARD mode.

The sequence: wait for the vehicle's heartbeat; ask for ATTITUDE, LOCAL_POSITION_NED and
HIGHRES_IMU at the telemetry rate; stream hold setpoints for ``prestream`` s (PX4 enters
OFFBOARD only after more than 1 s of setpoints at more than 2 Hz); switch to OFFBOARD
(``MAV_CMD_DO_SET_MODE``, param1 = 1, param2 = 6); arm; then, every control tick (20 Hz),
build the env's observation from the latest telemetry (``frames.observation_from_telemetry``),
run the adviser and the actor (one jitted call), and send ``SET_ATTITUDE_TARGET`` (see
``policy`` for the thrust mapping). ``--mode velocity`` sends the goal itself as a
``SET_POSITION_TARGET_LOCAL_NED`` velocity setpoint instead: the vehicle's own velocity loop
flies it, the baseline to compare the policy with.

Safety, as the exit codes say:

* 0: the flight ended (``--duration`` or Ctrl-C/SIGTERM), the vehicle landed and disarmed;
* 3: telemetry went stale for longer than ``hold_limit``: hold setpoints (level, hover
  thrust) were sent from ``stale_limit`` on, then the bridge asked to land and stopped;
* 4: the link was lost (no heartbeat for ``link_timeout`` s), or none came at the start;
* 5: the vehicle refused OFFBOARD or arming, or left OFFBOARD during the flight;
* 6: the vehicle did not report landed within ``land_timeout`` s (it was left in AUTO.LAND).

A NaN in the policy's output sends a hold setpoint for that tick; an output outside [-1, 1]
is clipped; both are counted. Malformed and unexpected messages are counted and dropped.

**The link streams on its own.** A :class:`LinkThread` receives every message (so the
link-loss timer never waits for the policy), sends a heartbeat at 1 Hz and the latest setpoint
at the control rate, whatever the policy is doing. The control loop hands it each new setpoint;
while the policy is late, the stream repeats the last one; a setpoint older than
``late_hold`` s is replaced by a hover, and one older than ``late_land`` s asks the vehicle to
land (exit 3, said in the log). The policy's latency is measured on every tick and reported
per flight (p50, p99, max). Every clock is ``time.monotonic()`` (times ``speed``).
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from typing import Optional

import numpy as np

from . import frames
from . import link as link_lib
from . import policy as policy_lib
from .flight_log import FlightLog, flight_summary, strict_json, target_row, vector_fields
from .link import mavlink
from .link_thread import LinkThread
from .options import EXIT_LINK, EXIT_NOT_LANDED, EXIT_OK, EXIT_REFUSED, EXIT_STALE, FlightError, FlyOptions

SYSTEM_ID, COMPONENT_ID = 255, mavlink.MAV_COMP_ID_ONBOARD_COMPUTER


class Bridge:
    def __init__(
        self,
        conn,
        counters: link_lib.Counters,
        options: FlyOptions,
        env,
        flight_policy: Optional[policy_lib.FlightPolicy],
        log: FlightLog,
    ):
        self.conn, self.counters, self.options, self.env = conn, counters, options, env
        self.policy, self.log = flight_policy, log
        self.goal_sim = frames.ned_to_sim(options.goal_ned).astype(np.float32)
        self.start = time.monotonic()
        self.latest = {}  # message type -> (receive time, message)
        self.heartbeat_at = None
        self.vehicle = None  # (system, component)
        self.mode = (0, 0)
        self.armed = False
        self.landed_state = mavlink.MAV_LANDED_STATE_UNDEFINED
        self.acks = []
        self.requested = {}  # command -> the state it asks for, until acknowledged
        self.texts = []
        self.stopping = None  # why the flight is to end
        self.counts = {"ticks": 0, "hold_stale": 0, "hold_nan": 0, "clipped": 0}
        self.events = []
        self.memory = flight_policy.initial_memory() if flight_policy is not None else None
        self.landing_late = False
        self.send_lock = threading.Lock()  # pymavlink's sender (sequence, signing) is one per link
        self.latency = []  # seconds of each policy step
        self.link = LinkThread(self)

    # ---- time and messages ---------------------------------------------------------------
    def now(self) -> float:
        """Seconds since the bridge started, in simulated time (times ``speed``)."""
        return (time.monotonic() - self.start) * self.options.speed

    def event(self, kind: str, **fields) -> None:
        self.events.append({"t": round(self.now(), 3), "event": kind, **fields})
        print(
            f"fly [{self.now():7.2f} s] {kind}" + "".join(f" {k}={v}" for k, v in fields.items()),
            file=sys.stderr,
            flush=True,
        )

    def poll(self) -> None:
        for msg in link_lib.receive(self.conn, self.counters):
            self.handle(msg)

    def handle(self, msg) -> None:
        kind, source = msg.get_type(), (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                self.counters.ignored += 1
                return
            if self.vehicle is None:
                self.vehicle = source
                self.event("vehicle", system=source[0], component=source[1], autopilot=msg.autopilot)
            if source != self.vehicle:
                self.counters.ignored += 1
                return
            self.heartbeat_at = self.now()
            mode = link_lib.unpack_custom_mode(msg.custom_mode)
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            if mode != self.mode or armed != self.armed:
                self.event("vehicle_state", mode=link_lib.mode_name(*mode), armed=armed)
            self.mode, self.armed = mode, armed
        elif self.vehicle is None or source[0] != self.vehicle[0]:
            self.counters.ignored += 1
            return
        elif kind in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU"):
            if not _finite_fields(msg):
                self.counters.bad(f"{kind}: non-finite field")
                return
            self.latest[kind] = (self.now(), msg)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "COMMAND_ACK":
            self.acks.append((msg.command, msg.result))
            # an accepted mode or arming command takes effect now; the next heartbeat confirms it
            if msg.result == mavlink.MAV_RESULT_ACCEPTED and msg.command in self.requested:
                value = self.requested.pop(msg.command)
                if msg.command in (mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_NAV_LAND):
                    self.mode = value
                elif msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                    self.armed = value
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            self.texts.append(text)
            self.event("vehicle_says", text=repr(text))
        else:
            self.counters.ignored += 1
            return
        self.counters.handled += 1

    def command(self, command: int, *params) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        with self.send_lock:
            self.conn.mav.command_long_send(self.vehicle[0], self.vehicle[1], command, 0, *p)

    def begin_tick(self) -> float:
        """Read what has arrived (the link thread does, once it runs), fail on a lost link or a
        policy late past ``late_land``, and return the time."""
        if not self.link.is_alive():
            self.poll()
        if self.link.error is not None:
            raise self.link.error
        self.check_link()
        if self.link.land_asked and not self.landing_late:
            self.landing_late = True  # land (its loop comes back here), then end the flight
            self.land()
            raise FlightError(
                EXIT_STALE, f"the policy was late by more than {self.options.late_land:g} s: hovered, then landed"
            )
        return self.now()

    def check_link(self) -> None:
        if self.heartbeat_at is not None and self.now() - self.heartbeat_at > self.options.link_timeout:
            raise FlightError(
                EXIT_LINK, f"link lost: no heartbeat from the vehicle for {self.now() - self.heartbeat_at:.1f} s"
            )

    def wait(self, seconds: float) -> None:
        time.sleep(max(0.0, seconds) / self.options.speed)

    # ---- telemetry -------------------------------------------------------------------------
    def telemetry(self):
        """(Telemetry, fresh): the latest of the three messages, and whether all are recent."""
        needed = ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU")
        if any(k not in self.latest for k in needed):
            return None, False
        att, pos, imu = (self.latest[k][1] for k in needed)
        fresh = all(self.now() - self.latest[k][0] <= self.options.stale_limit for k in needed)
        t = frames.Telemetry(
            position_ned=np.array([pos.x, pos.y, pos.z]),
            velocity_ned=np.array([pos.vx, pos.vy, pos.vz]),
            euler_ned=np.array([att.roll, att.pitch, att.yaw]),
            gyro_frd=np.array([imu.xgyro, imu.ygyro, imu.zgyro]),
            accel_frd=np.array([imu.xacc, imu.yacc, imu.zacc]),
        )
        return t, fresh

    # ---- setpoints --------------------------------------------------------------------------
    def send_attitude(self, target: policy_lib.AttitudeTarget) -> None:
        """Hand the target to the link thread's stream (sent at once while it is not running)."""
        self._stream(self._emit_attitude, (target,))

    def send_velocity(self, v_ned) -> None:
        self._stream(self._emit_velocity, (tuple(float(v) for v in v_ned),))

    def _stream(self, emit, args) -> None:
        hover = (self._emit_velocity, ((0.0, 0.0, 0.0),)) if self.options.mode == "velocity" else None
        if hover is None and self.env is not None:
            hover = (self._emit_attitude, (policy_lib.hold_target(self.env, self.options.hover_thrust),))
        if self.link.is_alive():
            self.link.offer(emit, args, hover)
        else:
            with self.send_lock:
                emit(*args)

    def _boot_ms(self) -> int:
        """time_boot_ms of a setpoint: milliseconds on the bridge's clock, wrapped to uint32."""
        return int(self.now() * 1e3) & 0xFFFFFFFF

    def _emit_attitude(self, target: policy_lib.AttitudeTarget) -> None:
        q, no_rates = [float(x) for x in target.q], (0.0, 0.0, 0.0)
        self.conn.mav.set_attitude_target_send(
            self._boot_ms(), *self.vehicle, link_lib.ATTITUDE_TYPE_MASK, q, *no_rates, target.thrust
        )

    def _emit_velocity(self, v_ned) -> None:
        # position, then velocity, acceleration, yaw and yaw rate: only the velocity is used (the mask)
        position, velocity, rest = (0, 0, 0), [float(v) for v in v_ned], (0, 0, 0, 0, 0)
        self.conn.mav.set_position_target_local_ned_send(
            self._boot_ms(), *self.vehicle, mavlink.MAV_FRAME_LOCAL_NED, link_lib.VELOCITY_TYPE_MASK,
            *position, *velocity, *rest,
        )  # fmt: skip

    def hold(self) -> dict:
        if self.options.mode == "velocity":
            self.send_velocity((0.0, 0.0, 0.0))
            return {"v_sp_ned_x": 0.0, "v_sp_ned_y": 0.0, "v_sp_ned_z": 0.0}
        target = policy_lib.hold_target(self.env, self.options.hover_thrust)
        self.send_attitude(target)
        return target_row(target)

    def control(self, phase: str, telemetry, fresh: bool) -> dict:
        """Send this tick's setpoint; returns the log fields it adds."""
        if phase != "flight" or telemetry is None or not fresh:
            return self.hold()
        if self.options.mode == "velocity":
            self.send_velocity(self.options.goal_ned)
            return dict(zip(("v_sp_ned_x", "v_sp_ned_y", "v_sp_ned_z"), map(float, self.options.goal_ned)))
        observation, achieved = frames.observation_from_telemetry(
            telemetry, self.env.constants.true_accelerometer, self.env.config.gravity
        )
        started = time.monotonic()
        action, synthetic, self.memory = self.policy.act(self.memory, observation, achieved, self.goal_sim)
        self.latency.append(time.monotonic() - started)
        row = {
            **vector_fields("obs_", range(12), observation),
            **vector_fields("synthetic_", "xyz", synthetic),
            **vector_fields("integral_", "xyz", np.asarray(self.memory.integral)),
        }
        if not np.all(np.isfinite(action)):
            self.counts["hold_nan"] += 1
            return {**row, **self.hold(), "hold": 1}
        if np.any(np.abs(action) > 1.0):
            self.counts["clipped"] += 1
            row["clipped"] = 1
        action = np.clip(action, -1.0, 1.0)
        setpoint = policy_lib.setpoint_of_action(action, self.env.config)
        body_vz = float(
            (
                frames.rotation_from_euler(*frames.euler_ned_to_sim(*telemetry.euler_ned)).T
                @ frames.ned_to_sim(telemetry.velocity_ned)
            )[2]
        )
        target = policy_lib.attitude_target(setpoint, body_vz, self.env, self.options.hover_thrust)
        self.send_attitude(target)
        return {**row, **vector_fields("action_", range(4), action), **target_row(target)}

    # ---- the flight ---------------------------------------------------------------------------
    def connect(self) -> None:
        o = self.options
        deadline = self.now() + o.heartbeat_timeout
        while self.heartbeat_at is None:
            if self.now() > deadline:
                raise FlightError(
                    EXIT_LINK,
                    f"no heartbeat from a vehicle within {o.heartbeat_timeout:g} s; "
                    "is it running, and is --connect right?",
                )
            self.poll()
            self.wait(0.02)
        self.link.start()  # from here on the link thread receives, and streams heartbeats and setpoints
        interval = 1e6 / o.telemetry_rate
        for name in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU"):
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(mavlink, f"MAVLINK_MSG_ID_{name}"), interval)
        while self.telemetry()[0] is None:
            if self.now() > deadline:
                missing = [k for k in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU") if k not in self.latest]
                raise FlightError(
                    EXIT_LINK, f"no {', '.join(missing)} from the vehicle within {o.heartbeat_timeout:g} s"
                )
            self.begin_tick()
            self.wait(0.02)

    def take_off(self) -> None:
        """Arm and climb to ``takeoff`` m under the vehicle's own control (AUTO.TAKEOFF), so that
        OFFBOARD starts in the air, as a PX4 flight usually does."""
        o = self.options
        start, last_request = self.now(), -math.inf
        while True:
            now = self.begin_tick()
            telemetry, _ = self.telemetry()
            altitude = -float(telemetry.position_ned[2]) if telemetry is not None else 0.0
            if self.mode == (link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LOITER) and altitude >= 0.9 * o.takeoff:
                self.event("airborne", altitude=round(altitude, 2))
                return
            if self.stopping:
                return
            if now - last_request > 0.5:
                if not self.armed:
                    self.requested[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = True
                    self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                elif self.mode[0] != link_lib.MAIN_AUTO:
                    self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, o.takeoff)
                last_request = now
            if now - start > 10.0 + 2.0 * o.takeoff:
                raise FlightError(
                    EXIT_REFUSED,
                    f"the vehicle did not take off to {o.takeoff:g} m "
                    f"(mode {link_lib.mode_name(*self.mode)}, altitude {altitude:.2f} m)",
                )
            self.wait(0.05)

    def fly(self) -> int:
        o = self.options
        if self.policy is not None:
            self.policy.warm_up()
        self.connect()
        if o.takeoff > 0:
            self.take_off()
            if self.stopping:
                self.event("flight_end", why=self.stopping, phase="takeoff")
                return self.land() if self.armed else EXIT_OK
        period = 1.0 / o.rate
        phase, phase_start, last_request = "prestream", self.now(), -math.inf
        stale_since = None
        next_tick = self.now()
        while True:
            now = self.begin_tick()
            telemetry, fresh = self.telemetry()
            offboard = self.mode[0] == link_lib.MAIN_OFFBOARD
            if phase == "prestream" and now - phase_start > o.prestream:
                phase, phase_start = "switching", now
            if phase == "switching":
                if offboard and self.armed:
                    phase, phase_start = "flight", now
                    self.memory = self.policy.initial_memory() if self.policy is not None else None
                    self.event("flight_start")
                elif now - last_request > 0.5:
                    if not offboard:
                        self.requested[mavlink.MAV_CMD_DO_SET_MODE] = (link_lib.MAIN_OFFBOARD, 0)
                        self.command(
                            mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            link_lib.MAIN_OFFBOARD,
                        )
                    else:
                        self.requested[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = True
                        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                    last_request = now
                if now - phase_start > 5.0:
                    raise FlightError(
                        EXIT_REFUSED,
                        f"the vehicle did not enter OFFBOARD and arm within 5 s "
                        f"(mode {link_lib.mode_name(*self.mode)}, armed {self.armed}; "
                        f"acks {self.acks[-4:]})",
                    )
            if self.stopping and phase != "flight":
                self.event("flight_end", why=self.stopping, phase=phase)
                return self.land() if self.armed else EXIT_OK
            if phase == "flight":
                if not offboard:
                    raise FlightError(EXIT_REFUSED, f"the vehicle left OFFBOARD (now {link_lib.mode_name(*self.mode)})")
                if not fresh:
                    stale_since = now if stale_since is None else stale_since
                    self.counts["hold_stale"] += 1
                    if now - stale_since > o.hold_limit:
                        self.event("telemetry_stale", seconds=round(now - stale_since, 2))
                        self.land()
                        raise FlightError(
                            EXIT_STALE, f"telemetry stale for {now - stale_since:.1f} s: held, then asked to land"
                        )
                else:
                    stale_since = None
                if self.stopping or (o.duration is not None and now - phase_start >= o.duration):
                    self.event("flight_end", why=self.stopping or "duration")
                    return self.land()
            row = self.control(phase, telemetry, fresh)
            self.counts["ticks"] += 1
            self.log_tick(phase, telemetry, fresh, row)
            next_tick += period
            self.wait(next_tick - self.now())

    def land(self) -> int:
        """Ask to land, wait for the ground, disarm."""
        self.link.end_stream()
        o = self.options
        start, last_request = self.now(), -math.inf
        while True:
            now = self.begin_tick()
            landing = self.mode == (link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LAND)
            if not self.armed:
                self.event("disarmed")
                return EXIT_OK
            if now - last_request > 0.5:
                if self.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND:
                    self.requested[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = False
                    self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
                elif not landing:
                    self.requested[mavlink.MAV_CMD_NAV_LAND] = (link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LAND)
                    self.command(mavlink.MAV_CMD_NAV_LAND)
                last_request = now
            if now - start > o.land_timeout:
                raise FlightError(
                    EXIT_NOT_LANDED,
                    f"the vehicle did not report landed within {o.land_timeout:g} s; it is left in AUTO.LAND",
                )
            telemetry, fresh = self.telemetry()
            self.log_tick("landing", telemetry, fresh, {})
            self.wait(0.05)

    def log_tick(self, phase, telemetry, fresh, row) -> None:
        fields = {
            "t": round(self.now(), 4),
            "phase": phase,
            "mode": link_lib.mode_name(*self.mode),
            "armed": int(self.armed),
            "fresh": int(bool(fresh)),
            "hold": row.pop("hold", 0),
            "clipped": row.pop("clipped", 0),
            **vector_fields("goal_", "xyz", self.goal_sim),
            **row,
        }
        if telemetry is not None:
            fields.update(vector_fields("v_ned_", "xyz", telemetry.velocity_ned))
            fields.update(vector_fields("euler_ned_", ("roll", "pitch", "yaw"), telemetry.euler_ned))
            fields.update(vector_fields("gyro_frd_", "xyz", telemetry.gyro_frd))
            fields.update(vector_fields("accel_frd_", "xyz", telemetry.accel_frd))
            fields.update(vector_fields("achieved_", "xyz", frames.ned_to_sim(telemetry.velocity_ned)))
        self.log.write(**fields)


def _finite_fields(msg) -> bool:
    for name in msg.get_fieldnames():
        value = getattr(msg, name)
        if isinstance(value, float) and not math.isfinite(value):
            return False
    return True


def fly(
    connect: str, options: FlyOptions, env, flight_policy, out_dir: str, signing_key: Optional[bytes] = None
) -> tuple[int, dict]:
    """Fly; returns (exit code, summary). The log is in ``out_dir`` whatever happens."""
    counters = link_lib.Counters()
    conn = link_lib.connect(connect, SYSTEM_ID, COMPONENT_ID, signing_key, counters)  # before any folder is made
    try:
        log = FlightLog(out_dir)
    except BaseException:
        conn.close()
        raise
    bridge = Bridge(conn, counters, options, env, flight_policy, log)
    previous = {}

    def request_stop(signum, _frame):
        bridge.stopping = signal.Signals(signum).name

    for sig in (signal.SIGINT, signal.SIGTERM):
        previous[sig] = signal.signal(sig, request_stop)
    code, message = EXIT_OK, "landed and disarmed"
    try:
        code = bridge.fly()
    except FlightError as err:
        code, message = err.code, str(err)
    finally:
        bridge.link.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        summary = strict_json(flight_summary(bridge, code, message))  # NaN -> None, as flight.json holds it
        log.close(summary)
        conn.close()
    return code, summary
