"""The loopback vehicle's settings (:class:`VehicleConfig`, PX4's defaults) and its telemetry
streams, for :mod:`aac_jax.deploy.vehicle`."""

from __future__ import annotations

import dataclasses
from typing import Optional

from .link import mavlink

STREAMS = {
    "HEARTBEAT": 1.0,
    "ATTITUDE": 100.0,
    "LOCAL_POSITION_NED": 30.0,
    "HIGHRES_IMU": 50.0,
    "EXTENDED_SYS_STATE": 5.0,
}
"""PX4's default rates (Hz) on an onboard link."""
MESSAGE_IDS = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "HIGHRES_IMU": mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
}


@dataclasses.dataclass(frozen=True)
class VehicleConfig:
    """The loopback vehicle's behaviour; the defaults are PX4's."""

    speed: float = 1.0
    """Simulated seconds per wall-clock second."""
    physics_period: float = 0.005
    """Simulated seconds per physics chunk (telemetry is sent between chunks)."""
    inner_period: Optional[float] = None
    """Seconds between inner-controller updates (None: the env's control step)."""
    offboard_min_stream: float = 1.0
    """Setpoints must have streamed this long (s) before OFFBOARD is accepted."""
    offboard_max_gap: float = 0.5
    """... with no gap this long (s) or longer, i.e. at more than 2 Hz."""
    offboard_loss_timeout: float = 1.0
    """No setpoint for this long (s) in OFFBOARD triggers the failsafe (PX4's COM_OF_LOSS_T)."""
    takeoff_speed: float = 1.5
    """Climb speed of AUTO.TAKEOFF, m/s (MPC_TKO_SPEED)."""
    land_speed: float = 0.7
    """Descent speed of AUTO.LAND, m/s (MPC_LAND_SPEED)."""
    disarm_after_landing: float = 2.0
    """Seconds on the ground after which a landed vehicle disarms itself (COM_DISARM_LAND)."""
    max_tilt: float = 0.35
    """Tilt limit of the velocity loop, rad."""
    velocity_gains: tuple = (1.8, 0.4, 4.0, 2.0)
    """(xy P, xy I, z P, z I) of the velocity loop, acceleration per m/s (PX4's defaults)."""
    velocity_loop_period: Optional[float] = None
    """Seconds between the OFFBOARD velocity loop's updates, its output (through the inner loop)
    held between them, as a policy's attitude setpoints are (None: every physics chunk, as
    PX4's fast loop runs; the policy's 0.05 makes the loop act at the policy's 20 Hz)."""
    velocity_from_telemetry: bool = False
    """The velocity loop reads the velocity this vehicle last sent in LOCAL_POSITION_NED
    (float32, at the telemetry rate: what an offboard policy sees), not the true state."""


BATCHES = (1, 2, 4, 8, 16)
"""Physics chunks one compiled call integrates when the vehicle has fallen behind the wall clock."""
OWN_LOOP_BATCH = 4
"""The most chunks a batch takes while the vehicle's own loops (velocity, hold, land) fly it: when
late, they run once per batch, at worst every 20 ms instead of every 5 ms chunk."""
