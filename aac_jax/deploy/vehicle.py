"""``aac-jax sim-vehicle``: a loopback vehicle that speaks MAVLink as PX4 does, flown by the
project's quadcopter model and its inner controller.

No PX4 or ArduPilot simulator can be installed here (docs/method.md, MAVLink and PX4), so the bridge
is tested against this process over real UDP. What it copies from PX4:

* HEARTBEAT at 1 Hz as ``MAV_TYPE_QUADROTOR`` / ``MAV_AUTOPILOT_PX4``, custom mode packed
  (main mode in bits 16-23), armed flag in ``base_mode``;
* telemetry at PX4's defaults for an onboard link (mavlink_main.cpp, MAVLINK_MODE_ONBOARD):
  ATTITUDE 100 Hz, LOCAL_POSITION_NED 30 Hz, HIGHRES_IMU 50 Hz, EXTENDED_SYS_STATE 5 Hz;
  ``MAV_CMD_SET_MESSAGE_INTERVAL`` changes them;
* COMMAND_ACK for every COMMAND_LONG addressed to it;
* OFFBOARD (``MAV_CMD_DO_SET_MODE``, param2 = 6) only after setpoints have streamed for more
  than 1 s at more than 2 Hz (every gap under 0.5 s), else TEMPORARILY_REJECTED;
* ``MAV_CMD_NAV_TAKEOFF`` (param7: metres above the ground here) climbs at 1.5 m/s, then
  holds (AUTO.LOITER): OFFBOARD can then start in the air, as flights usually do;
* arming and disarming (``MAV_CMD_COMPONENT_ARM_DISARM``); disarming in the air is denied
  unless forced (param2 = 21196); auto-disarm 2 s after landing (COM_DISARM_LAND);
* the offboard-loss failsafe: no setpoint for 1 s (COM_OF_LOSS_T) in OFFBOARD switches to
  AUTO.LAND, which descends at 0.7 m/s (MPC_LAND_SPEED) onto a flat ground at z = 0;
* with a signing key, only correctly signed MAVLink 2 packets are accepted.

Setpoints: ``SET_ATTITUDE_TARGET`` (quaternion + thrust; thrust maps to a collective of
``thrust * V_max``) drives the env's own inner loop (attitude P, rate P, mixer), and
``SET_POSITION_TARGET_LOCAL_NED`` with type_mask 3527 drives a velocity loop with PX4's
default P and I acceleration gains (MPC_XY_VEL_P_ACC 1.8, _I_ 0.4; MPC_Z_VEL_P_ACC 4,
_I_ 2) turned into tilt and collective, through the standard X mixer (PX4's attitude
control is sane; the env's stated mixer, which the policy was trained with, pitches from
the yaw-rate loop and serves attitude setpoints only). Under attitude setpoints the inner loop updates every
``inner_period`` (the env's control step by default, so that a flight sees the zero-order
hold the policy was trained with); the vehicle's own loops update at every physics chunk, as
PX4's fast attitude control does. The rigid body steps at the env's 1 ms in chunks of ``physics_period``.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from aac_jax.errors import BadInput

from . import frames
from . import link as link_lib
from .link import mavlink
from .vehicle_config import BATCHES, MESSAGE_IDS, OWN_LOOP_BATCH, STREAMS, VehicleConfig

SYSTEM_ID, COMPONENT_ID = 1, 1


class SimVehicle:
    """The vehicle's state machine and physics; ``run`` is its real-time loop, whose simulated
    time follows ``time.monotonic()`` (times ``speed``): a late iteration integrates the physics
    chunks it missed, so the offboard-loss, arming and telemetry timers, which all run on the
    simulated time, keep the wall clock's time as a real autopilot does."""

    def __init__(self, env, conn, counters: link_lib.Counters, config: VehicleConfig = VehicleConfig(), events=None):
        self.env, self.conn, self.counters, self.config = env, conn, counters, config
        self.events = events
        self.inner_period = config.inner_period or env.dt
        self.chunk_steps = max(1, int(round(config.physics_period / env.config.internal_dt)))
        self.physics_period = self.chunk_steps * env.config.internal_dt
        # one compiled physics step per batch size: a late tick integrates the chunks it missed in
        # one call (up to the next controller update), so that simulated time keeps to the wall clock
        self._advance = {
            n: jax.jit(lambda phys, volts, n=n: env.run_internal(phys, volts, n * self.chunk_steps)) for n in BATCHES
        }
        self._inner = jax.jit(env.attitude_controller, static_argnames="standard_mixer")
        # every physics state and voltage vector committed to one device, so that the jitted
        # chunk and inner loop see one input signature and compile once (an uncommitted array
        # from a replace() would make a second one inside the real-time loop)
        device = jax.devices()[0]
        self._put = lambda tree: jax.device_put(tree, device)
        self.phys = self._put(env.physics_at_rest())
        self.time = 0.0
        self.armed = False
        self.main_mode, self.sub_mode = link_lib.MAIN_POSCTL, 0
        self.on_ground = True
        self.ground_since = 0.0
        self.setpoint = None  # ("attitude", (roll, pitch, yaw) sim, collective V) or ("velocity", v_sim)
        self.setpoint_times = deque()
        self.stream_start = None
        self.last_setpoint = -math.inf
        self.volts = np.full(4, env.config.voltage_limits[0], np.float32)
        self.next_inner = 0.0
        self.velocity_integral = np.zeros(3)
        self.last_velocity_update = 0.0
        self.sent_velocity = None  # sim-frame velocity of the last LOCAL_POSITION_NED sent
        self.takeoff_altitude = 0.0
        self.yaw_hold = None  # the heading the vehicle's own velocity loop holds
        self.rates = dict(STREAMS)
        self.next_due = {name: 0.0 for name in STREAMS}
        self.failsafes = 0
        self.overruns = 0
        """Iterations that found the vehicle more than one physics chunk behind the wall clock."""
        self.worst_lag = 0.0
        """The most the simulated time was behind the wall clock's (times speed), seconds."""
        self.worst_lag_offboard = 0.0
        """The same while armed in OFFBOARD: during the flight itself."""
        self.max_altitude = 0.0

    # ---- bookkeeping -----------------------------------------------------------------
    def event(self, kind: str, **fields) -> None:
        record = {"t": round(self.time, 4), "event": kind, **fields}
        if self.events is not None:
            self.events.write(json.dumps(record) + "\n")
            self.events.flush()

    def status_text(self, text: str, severity=mavlink.MAV_SEVERITY_INFO) -> None:
        self.conn.mav.statustext_send(severity, text.encode()[:50])

    def set_mode(self, main: int, sub: int = 0, why: str = "") -> None:
        if (main, sub) != (self.main_mode, self.sub_mode):
            self.event(
                "mode",
                mode=link_lib.mode_name(main, sub),
                was=link_lib.mode_name(self.main_mode, self.sub_mode),
                why=why,
            )
            self.velocity_integral[:] = 0.0
            self.yaw_hold = None
        self.main_mode, self.sub_mode = main, sub

    def set_armed(self, armed: bool, why: str) -> None:
        if armed != self.armed:
            self.event("armed" if armed else "disarmed", why=why)
            self.status_text("Armed" if armed else f"Disarmed ({why})")
        self.armed = armed

    def stream_ready(self) -> bool:
        """Setpoints for longer than offboard_min_stream, no gap of offboard_max_gap or more."""
        c = self.config
        return (
            self.stream_start is not None
            and self.time - self.last_setpoint < c.offboard_max_gap
            and self.time - self.stream_start > c.offboard_min_stream
        )

    # ---- messages ----------------------------------------------------------------------
    def handle(self, msg) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, SYSTEM_ID) or kind not in HANDLERS:
            self.counters.ignored += 1
            return
        try:
            HANDLERS[kind](self, msg)
        except (ValueError, OverflowError) as err:  # non-finite or out-of-range fields
            self.counters.bad(f"{kind}: {err}")
            return
        self.counters.handled += 1

    def _note_setpoint(self) -> None:
        if self.time - self.last_setpoint >= self.config.offboard_max_gap:
            self.stream_start = self.time
        self.last_setpoint = self.time

    def on_attitude_target(self, msg) -> None:
        q = np.array(msg.q, np.float64)
        if not (np.all(np.isfinite(q)) and math.isfinite(msg.thrust) and np.linalg.norm(q) > 0.5):
            raise BadInput("non-finite or zero attitude target")
        roll, pitch, yaw = frames.euler_from_rotation(frames.rotation_from_quaternion(q))
        collective = float(np.clip(msg.thrust, 0.0, 1.0)) * self.env.config.voltage_limits[1]
        self.setpoint = ("attitude", frames.euler_ned_to_sim(roll, pitch, yaw), collective)
        self._note_setpoint()
        if self.attitude_setpoint_active():
            # applied at once and held until the next one: the bridge's ticks set the training's
            # zero-order hold, with no extra wait for this loop's own clock
            self.update_inner()
            self.next_inner = self.time + self.inner_period

    def on_position_target(self, msg) -> None:
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED or msg.type_mask != link_lib.VELOCITY_TYPE_MASK:
            raise BadInput(f"unsupported frame {msg.coordinate_frame} / type_mask {msg.type_mask}")
        v = np.array([msg.vx, msg.vy, msg.vz], np.float64)
        if not np.all(np.isfinite(v)):
            raise BadInput("non-finite velocity setpoint")
        if self.setpoint is None or self.setpoint[0] != "velocity":
            self.yaw_hold = None
        self.setpoint = ("velocity", frames.ned_to_sim(v))
        self._note_setpoint()

    def on_command(self, msg) -> None:
        result = self.command(msg)
        self.conn.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent())

    def command(self, msg) -> int:
        c = msg.command
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(params[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return mavlink.MAV_RESULT_DENIED
            main, sub = int(params[1]), int(params[2])
            if main == link_lib.MAIN_OFFBOARD:
                if not self.stream_ready():
                    self.event(
                        "offboard_rejected",
                        stream_s=None if self.stream_start is None else round(self.time - self.stream_start, 3),
                    )
                    self.status_text(
                        "Offboard rejected: no setpoint stream >2 Hz for >1 s", mavlink.MAV_SEVERITY_WARNING
                    )
                    return mavlink.MAV_RESULT_TEMPORARILY_REJECTED
                self.set_mode(main, 0, "command")
                return mavlink.MAV_RESULT_ACCEPTED
            if (main, sub if main == link_lib.MAIN_AUTO else 0) in link_lib.MODE_NAMES:
                self.set_mode(main, sub if main == link_lib.MAIN_AUTO else 0, "command")
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_DENIED
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if params[0] >= 0.5:
                self.set_armed(True, "command")
                self.ground_since = self.time
                return mavlink.MAV_RESULT_ACCEPTED
            if self.on_ground or int(params[1]) == link_lib.FORCE_DISARM:
                self.set_armed(False, "command")
                return mavlink.MAV_RESULT_ACCEPTED
            return mavlink.MAV_RESULT_DENIED
        if c == mavlink.MAV_CMD_NAV_TAKEOFF:
            if not self.armed or not math.isfinite(params[6]) or params[6] <= 0:
                return mavlink.MAV_RESULT_DENIED
            self.takeoff_altitude = float(params[6])  # metres above the ground (PX4 takes AMSL)
            self.set_mode(link_lib.MAIN_AUTO, link_lib.SUB_AUTO_TAKEOFF, "command")
            return mavlink.MAV_RESULT_ACCEPTED
        if c == mavlink.MAV_CMD_NAV_LAND:
            self.set_mode(link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LAND, "command")
            return mavlink.MAV_RESULT_ACCEPTED
        if c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            names = {v: k for k, v in MESSAGE_IDS.items()}
            name = names.get(int(params[0]))
            if name is None:
                return mavlink.MAV_RESULT_UNSUPPORTED
            interval = params[1]
            self.rates[name] = STREAMS[name] if interval == 0 else (0.0 if interval < 0 else 1e6 / interval)
            self.event("message_interval", message=name, hz=round(self.rates[name], 3))
            return mavlink.MAV_RESULT_ACCEPTED
        return mavlink.MAV_RESULT_UNSUPPORTED

    # ---- control and physics -------------------------------------------------------------
    def velocity_loop(self, v_sp_sim: np.ndarray):
        """(roll, pitch, yaw) sim and collective volts of a world-velocity setpoint (PX4-like P + I)."""
        c, env = self.config, self.env
        kp_xy, ki_xy, kp_z, ki_z = c.velocity_gains
        v = np.asarray(self.phys.data.qvel, np.float64)[:3]  # one transfer, then NumPy (a jax slice dispatches)
        if c.velocity_from_telemetry and self.sent_velocity is not None:
            v = self.sent_velocity
        error = v_sp_sim - v
        dt = min(self.time - self.last_velocity_update, max(self.inner_period, c.velocity_loop_period or 0.0))
        self.last_velocity_update = self.time
        self.velocity_integral = np.clip(self.velocity_integral + error * dt, -2.0, 2.0)
        accel = np.array([kp_xy, kp_xy, kp_z]) * error + np.array([ki_xy, ki_xy, ki_z]) * self.velocity_integral
        g = env.config.gravity
        horizontal, vertical = accel[:2], max(accel[2] + g, 0.2 * g)
        limit = vertical * math.tan(c.max_tilt)
        norm = np.linalg.norm(horizontal)
        if norm > limit:
            horizontal = horizontal * limit / norm
        force = np.array([horizontal[0], horizontal[1], vertical])
        # tilt in the heading frame; the heading is held where this loop took over (type_mask 3527
        # leaves the yaw to the vehicle), or it would drift and drag the tilt round with it
        yaw = _yaw(np.asarray(self.phys.data.qpos))
        if self.yaw_hold is None:
            self.yaw_hold = yaw
        cy, sy = math.cos(yaw), math.sin(yaw)
        heading = np.array([cy * force[0] + sy * force[1], -sy * force[0] + cy * force[1], force[2]])
        d = heading / np.linalg.norm(heading)
        roll, pitch = math.asin(-d[1]), math.atan2(d[0], d[2])
        thrust = env.constants.mass * np.linalg.norm(force)
        k = env.config
        volts = k.motor_phi * math.sqrt(thrust / 4.0 / k.thrust_coeffs[0]) + k.motor_mm * k.motor_ra / k.motor_phi
        return (roll, pitch, self.yaw_hold), volts

    def warm_up(self) -> None:
        """Compile the physics chunk and both mixers' inner loops before the real-time loop: a
        compile inside it (the first takeoff, the first policy setpoint) stalls the heartbeat."""
        for advance in self._advance.values():
            jax.block_until_ready(advance(self.phys, self._put(np.asarray(self.volts, np.float32))))
        for standard in (True, False):
            zero = np.float32(0.0)
            jax.block_until_ready(self._inner(self.phys, zero, zero, zero, zero, standard_mixer=standard))

    def attitude_setpoint_active(self) -> bool:
        return (
            self.armed
            and self.main_mode == link_lib.MAIN_OFFBOARD
            and self.setpoint is not None
            and self.setpoint[0] == "attitude"
        )

    def held_period(self) -> Optional[float]:
        """Seconds the inner loop's output is held in the current mode (None: updated every chunk)."""
        if self.attitude_setpoint_active():
            return self.inner_period
        velocity_setpoint = (
            self.armed
            and self.main_mode == link_lib.MAIN_OFFBOARD
            and self.setpoint is not None
            and self.setpoint[0] == "velocity"
        )
        return self.config.velocity_loop_period if velocity_setpoint else None

    def update_inner(self) -> None:
        if not self.armed:
            self.volts = np.full(4, self.env.config.voltage_limits[0], np.float32)
            return
        offboard = self.main_mode == link_lib.MAIN_OFFBOARD
        if offboard and self.time - self.last_setpoint > self.config.offboard_loss_timeout:
            self.failsafes += 1
            self.set_mode(link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LAND, "failsafe: offboard setpoints lost")
            self.status_text("Failsafe: offboard signal lost, landing", mavlink.MAV_SEVERITY_CRITICAL)
            offboard = False
        attitude_setpoint = offboard and self.setpoint is not None and self.setpoint[0] == "attitude"
        if attitude_setpoint:
            (roll, pitch, yaw), collective = self.setpoint[1], self.setpoint[2]
        elif offboard and self.setpoint is not None:
            (roll, pitch, yaw), collective = self.velocity_loop(self.setpoint[1])
        elif self.main_mode == link_lib.MAIN_AUTO and self.sub_mode == link_lib.SUB_AUTO_TAKEOFF:
            if float(np.asarray(self.phys.data.qpos)[2]) >= self.takeoff_altitude - 0.05:
                self.set_mode(link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LOITER, "takeoff altitude reached")
            (roll, pitch, yaw), collective = self.velocity_loop(np.array([0.0, 0.0, self.config.takeoff_speed]))
        elif self.main_mode == link_lib.MAIN_AUTO and self.sub_mode == link_lib.SUB_AUTO_LAND:
            (roll, pitch, yaw), collective = self.velocity_loop(np.array([0.0, 0.0, -self.config.land_speed]))
        else:  # hold modes: hover in place
            (roll, pitch, yaw), collective = self.velocity_loop(np.zeros(3))
        # the policy's setpoints meet the inner loop it was trained with; the vehicle's own
        # velocity loop (velocity setpoints, landing, hold) flies with the standard X mixer
        # float32 scalars in every mode: one compiled inner loop per mixer (see warm_up)
        angles = [np.float32(x) for x in (pitch, roll, yaw, collective)]
        self.volts = np.asarray(self._inner(self.phys, *angles, standard_mixer=not attitude_setpoint))

    def step_physics(self, chunks: int = 1) -> None:
        phys = self._advance[chunks](self.phys, self._put(np.asarray(self.volts, np.float32)))
        qpos, qvel = np.asarray(phys.data.qpos), np.asarray(phys.data.qvel)
        # the compiled step's output is on the device already: only a state changed here on the
        # host goes back through device_put (of every leaf, the bulk of a chunk's cost otherwise)
        changed = False
        if not self.armed:  # motors off: the rotors stop
            phys = phys.replace(rotor_speed=jnp.zeros((4,), jnp.float32))
            changed = True
        if qpos[2] <= 0.0:  # flat ground: no sinking, no sliding, level
            changed = True
            yaw = _yaw(qpos)
            qpos = np.concatenate([[qpos[0], qpos[1], 0.0], [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]])
            descending = qvel[2] <= 0.0
            if descending:
                qvel = np.zeros(6)
            phys = phys.replace(
                data=phys.data.replace(qpos=jnp.asarray(qpos, jnp.float32), qvel=jnp.asarray(qvel, jnp.float32))
            )
            if not self.on_ground and descending:
                self.event("touchdown")
                self.ground_since = self.time
            self.on_ground = self.on_ground or descending
        elif qpos[2] > 0.02:
            if self.on_ground:
                self.event("takeoff")
            self.on_ground = False
        self.max_altitude = max(self.max_altitude, float(qpos[2]))
        self.phys = self._put(phys) if changed else phys
        self.time += chunks * self.physics_period
        landing = self.main_mode == link_lib.MAIN_AUTO and self.sub_mode == link_lib.SUB_AUTO_LAND
        if (
            self.armed
            and self.on_ground
            and landing
            and self.time - self.ground_since > self.config.disarm_after_landing
        ):
            self.set_armed(False, "landed")
            self.set_mode(link_lib.MAIN_POSCTL, 0, "landed")

    # ---- telemetry -----------------------------------------------------------------------
    def landed_state(self) -> int:
        if self.on_ground:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.main_mode == link_lib.MAIN_AUTO and self.sub_mode == link_lib.SUB_AUTO_LAND:
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def send_telemetry(self) -> None:
        due = [name for name, hz in self.rates.items() if hz > 0 and self.time >= self.next_due[name]]
        if not due:
            return
        link_lib.keep_signing_clock(self.conn)
        t = frames.telemetry_from_sim(
            np.asarray(self.phys.data.qpos), np.asarray(self.phys.data.qvel), np.asarray(self.phys.specific_force)
        )
        ms, us = int(self.time * 1e3), int(self.time * 1e6)
        mav = self.conn.mav
        for name in due:
            self.next_due[name] = max(self.next_due[name] + 1.0 / self.rates[name], self.time)
            if name == "HEARTBEAT":
                base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                    mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
                )
                mav.heartbeat_send(
                    mavlink.MAV_TYPE_QUADROTOR,
                    mavlink.MAV_AUTOPILOT_PX4,
                    base,
                    link_lib.pack_custom_mode(self.main_mode, self.sub_mode),
                    mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY,
                )
            elif name == "ATTITUDE":
                mav.attitude_send(ms, *t.euler_ned, *t.gyro_frd)
            elif name == "LOCAL_POSITION_NED":
                mav.local_position_ned_send(ms, *t.position_ned, *t.velocity_ned)
                self.sent_velocity = frames.ned_to_sim(np.asarray(t.velocity_ned, np.float32))
            elif name == "HIGHRES_IMU":
                altitude = float(-t.position_ned[2])
                mav.highres_imu_send(
                    us, *t.accel_frd, *t.gyro_frd, 0.2, 0.0, 0.4, 1013.25, 0.0, altitude, 20.0, 0b1111111111111, 0
                )
            elif name == "EXTENDED_SYS_STATE":
                mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, self.landed_state())

    # ---- the loop --------------------------------------------------------------------------
    def tick(self, due: int = 1) -> None:
        """Integrate the ``due`` physics chunks the wall clock asks for, reading what arrived
        before each batch (so that catching up never bunches the setpoints it stamps)."""
        while due > 0:
            for msg in link_lib.receive(self.conn, self.counters):
                self.handle(msg)
            due -= self.advance(due)

    def advance(self, most: int = 1) -> int:
        """Up to ``most`` physics chunks: the controllers when due, the rigid body, the telemetry;
        returns how many it integrated (a batch never passes a controller update)."""
        # the policy's attitude setpoints get the training's zero-order hold; the vehicle's own
        # loops run at every physics chunk, as PX4's fast attitude control does (at every batch
        # when the vehicle is late), unless velocity_loop_period holds them too (the like-for-like
        # baseline)
        held = self.held_period()
        if held is None or self.time >= self.next_inner - 1e-9:
            self.update_inner()
            self.next_inner = self.time + (held or self.inner_period)
        if held is None:  # the vehicle's own loops: every chunk on time, every batch when late
            room = OWN_LOOP_BATCH
        else:  # a held setpoint: a batch never passes its next update
            room = max(1, int(math.floor((self.next_inner - self.time) / self.physics_period + 1e-6)))
        chunks = max(n for n in BATCHES if n <= min(most, room))
        self.step_physics(chunks)
        self.send_telemetry()
        return chunks

    def run(self, duration: Optional[float] = None, stop=lambda: False) -> None:
        """Run until ``stop()`` or ``duration`` wall seconds, the simulated time kept to the wall
        clock's (times ``speed``): each iteration integrates every chunk due by now."""
        start = time.monotonic()
        while not stop() and (duration is None or time.monotonic() - start < duration):
            lag = (time.monotonic() - start) * self.config.speed - self.time
            due = int(lag / self.physics_period)
            if due < 1:
                time.sleep((self.physics_period - lag) / self.config.speed)
                continue
            if due > 1:
                self.overruns += 1
            self.worst_lag = max(self.worst_lag, lag)
            if self.armed and self.main_mode == link_lib.MAIN_OFFBOARD:
                self.worst_lag_offboard = max(self.worst_lag_offboard, lag)
            self.tick(due)

    def summary(self) -> dict:
        return {
            "sim_time_s": round(self.time, 3),
            "armed": self.armed,
            "mode": link_lib.mode_name(self.main_mode, self.sub_mode),
            "failsafes": self.failsafes,
            "max_altitude_m": round(self.max_altitude, 3),
            "overruns": self.overruns,
            "worst_lag_s": round(self.worst_lag, 4),
            "worst_lag_offboard_s": round(self.worst_lag_offboard, 4),
            "messages": self.counters.as_dict(),
        }


def _yaw(qpos) -> float:
    """Sim yaw of a free-body qpos (position, then the MuJoCo quaternion)."""
    return frames.euler_from_rotation(frames.rotation_from_quaternion(qpos[3:7]))[2]


HANDLERS = {
    "SET_ATTITUDE_TARGET": SimVehicle.on_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": SimVehicle.on_position_target,
    "COMMAND_LONG": SimVehicle.on_command,
    "HEARTBEAT": lambda self, msg: None,
}
