"""What ``aac-jax fly`` is asked (:class:`FlyOptions`) and how a flight can end: its exit codes
(see :mod:`aac_jax.deploy.bridge` for what each means) and :class:`FlightError`, which carries one."""

from __future__ import annotations

import dataclasses
from typing import Optional

EXIT_OK, EXIT_STALE, EXIT_LINK, EXIT_REFUSED, EXIT_NOT_LANDED = 0, 3, 4, 5, 6


class FlightError(RuntimeError):
    """A flight that had to stop; ``code`` is the process exit code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


@dataclasses.dataclass(frozen=True)
class FlyOptions:
    """How the bridge flies; the defaults suit PX4."""

    goal_ned: tuple
    """Commanded velocity (north, east, down), m/s."""
    mode: str = "attitude"
    """attitude (the policy, SET_ATTITUDE_TARGET) or velocity (the goal as a velocity setpoint)."""
    rate: float = 20.0
    """Control ticks per second (the env's 1/dt)."""
    telemetry_rate: float = 100.0
    """Rate asked for each telemetry message, Hz."""
    heartbeat_timeout: float = 10.0
    """Seconds to wait for the first heartbeat and the first telemetry."""
    link_timeout: float = 3.0
    """No heartbeat for this long (s) means the link is lost."""
    stale_limit: float = 0.5
    """Telemetry older than this (s) is stale: hold setpoints are sent."""
    hold_limit: float = 2.0
    """Stale for longer than this (s): ask to land and stop."""
    prestream: float = 1.5
    """Seconds of setpoints before asking for OFFBOARD (PX4 needs more than 1)."""
    takeoff: float = 0.0
    """Climb to this many metres with the vehicle's takeoff before OFFBOARD (0: start on the ground)."""
    duration: Optional[float] = None
    """Seconds of OFFBOARD flight before landing (None: until Ctrl-C or SIGTERM)."""
    land_timeout: float = 60.0
    """Seconds to wait for the vehicle to report landed."""
    hover_thrust: Optional[float] = None
    """Normalised hover thrust of the airframe (None: the loopback vehicle's, V_hover/V_max)."""
    speed: float = 1.0
    """Simulated seconds per wall second, to match a sim-vehicle run with --speed."""
    steady_window: float = 3.0
    """The steady-state error is the mean |v - goal| over the flight's last this many seconds."""
    late_hold: float = 0.25
    """The policy's setpoint older than this (s; five control periods at 20 Hz): the stream hovers."""
    late_land: float = 1.0
    """... older than this (s): the stream asks the vehicle to land, and the flight ends (exit 3)."""
    heartbeat_rate: float = 1.0
    """Heartbeats sent to the vehicle per second (MAVLink's 1 Hz)."""
