"""The bridge's link on its own thread (:class:`LinkThread`): every message received, a
heartbeat at 1 Hz and the latest setpoint at the control rate, whatever the policy is doing.

While the policy is late the stream repeats its last setpoint; one older than ``late_hold`` s
is replaced by a hover, and one older than ``late_land`` s asks the vehicle to land.
"""

from __future__ import annotations

import threading
import time
from typing import Optional

from . import link as link_lib
from .link import mavlink


class LinkThread(threading.Thread):
    """The bridge's link, on its own thread: every message received and handled (the bridge's
    state and its link-loss timer), a heartbeat at ``heartbeat_rate`` and the latest setpoint at
    the control rate, sent whatever the control loop is doing (see the module docstring)."""

    PERIOD = 0.002
    """Seconds between the thread's rounds (its receive and send checks)."""

    def __init__(self, bridge):
        """``bridge``: the :class:`aac_jax.deploy.bridge.Bridge` whose link, state and options this thread serves."""
        super().__init__(name="aac-jax-link", daemon=True)
        self.bridge = bridge
        self.stop_event = threading.Event()
        self.setpoint = None  # (send function, arguments, handed over at)
        self.hover = None  # the hover setpoint to send while the policy is late
        self.late_held = 0
        self.land_asked = False
        self.error: Optional[BaseException] = None

    def offer(self, send, args: tuple, hover=None) -> None:
        """The control loop's newest setpoint (``send(*args)``), and the hover to fall back to."""
        self.setpoint, self.hover = (send, args, self.bridge.now()), hover or self.hover

    def end_stream(self) -> None:
        """No more setpoints (landing: the vehicle flies its own descent); heartbeats go on."""
        self.setpoint = None

    def run(self) -> None:
        b, o = self.bridge, self.bridge.options
        next_heartbeat = next_setpoint = b.now()
        try:
            while not self.stop_event.is_set():
                b.poll()
                now = b.now()
                with b.send_lock:
                    link_lib.keep_signing_clock(b.conn)
                if now >= next_heartbeat:
                    with b.send_lock:
                        link_lib.send_heartbeat(
                            b.conn, mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                            mavlink.MAV_STATE_ACTIVE,
                        )  # fmt: skip
                    next_heartbeat = max(next_heartbeat + 1.0 / o.heartbeat_rate, now)
                if self.setpoint is not None and now >= next_setpoint:
                    self._send_setpoint(now)
                    next_setpoint = max(next_setpoint + 1.0 / o.rate, now)
                time.sleep(self.PERIOD / o.speed)
        except BaseException as err:  # noqa: BLE001 - handed to the control loop, which raises it
            self.error = err

    def _send_setpoint(self, now: float) -> None:
        b, o = self.bridge, self.bridge.options
        send, args, at = self.setpoint
        age = now - at
        if age > o.late_land and not self.land_asked and b.vehicle is not None:
            self.land_asked = True
            b.event("policy_late", seconds=round(age, 2), action="asked to land")
            b.requested[mavlink.MAV_CMD_NAV_LAND] = (link_lib.MAIN_AUTO, link_lib.SUB_AUTO_LAND)
            b.command(mavlink.MAV_CMD_NAV_LAND)
        if age > o.late_hold and self.hover is not None:
            if self.late_held == 0:
                b.event("policy_late", seconds=round(age, 2), action="hover")
            self.late_held += 1
            send, args = self.hover
        with b.send_lock:
            send(*args)

    def stop(self) -> None:
        self.stop_event.set()
        if self.is_alive():
            self.join(timeout=2.0)
