"""The MAVLink side shared by the bridge and the loopback vehicle: connections, signing,
PX4's mode numbers, and a receive loop that never lets a bad packet through or crash it.

MAVLink 2 is required (signing is a MAVLink 2 feature): ``MAVLINK20`` is set before
pymavlink is imported, which is how pymavlink chooses its protocol version.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Optional

from aac_jax.errors import BadInput

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink

# PX4's custom main modes (px4_custom_mode.h) and the AUTO sub-modes used here.
MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD = 1, 2, 3, 4, 5, 6
SUB_AUTO_TAKEOFF, SUB_AUTO_LOITER, SUB_AUTO_LAND = 2, 3, 6
MODE_NAMES = {
    (MAIN_MANUAL, 0): "MANUAL",
    (MAIN_ALTCTL, 0): "ALTCTL",
    (MAIN_POSCTL, 0): "POSCTL",
    (MAIN_AUTO, SUB_AUTO_TAKEOFF): "AUTO.TAKEOFF",
    (MAIN_AUTO, SUB_AUTO_LOITER): "AUTO.LOITER",
    (MAIN_AUTO, SUB_AUTO_LAND): "AUTO.LAND",
    (MAIN_ACRO, 0): "ACRO",
    (MAIN_OFFBOARD, 0): "OFFBOARD",
}

VELOCITY_TYPE_MASK = 3527
"""SET_POSITION_TARGET_LOCAL_NED: velocity only, yaw and yaw rate ignored."""
ATTITUDE_TYPE_MASK = 7
"""SET_ATTITUDE_TARGET: body rates ignored, attitude and thrust used."""
FORCE_DISARM = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that disarms in the air."""


def pack_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode as PX4 packs it: main mode in bits 16-23, sub mode in 24-31."""
    return (int(main) << 16) | (int(sub) << 24)


def unpack_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a packed HEARTBEAT.custom_mode."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def mode_name(main: int, sub: int = 0) -> str:
    return MODE_NAMES.get((main, sub if main == MAIN_AUTO else 0), f"main {main} sub {sub}")


SIGNING_EPOCH = 1420070400
"""MAVLink 2 signing timestamps count 10 us units from 2015-01-01 (Unix time of it)."""


def keep_signing_clock(conn) -> None:
    """Bring the link's signing timestamp up to the wall clock. pymavlink starts it at the wall
    clock and then only adds one per message sent, so a link that sends 400 messages a second
    falls behind real time by almost a second every second, and a peer that starts a minute later
    refuses all it sends as a replay ("bad new stream"). Called before each batch of sends."""
    signing = getattr(conn.mav, "signing", None)
    if signing is not None and getattr(signing, "sign_outgoing", False):
        now = int((time.time() - SIGNING_EPOCH) * 100_000)
        if signing.timestamp < now:
            signing.timestamp = now


def read_signing_key(path: str) -> bytes:
    """A 32-byte MAVLink 2 signing key from ``path``: 32 raw bytes, or 64 hex digits."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as err:
        raise BadInput(f"cannot read the signing key {path!r}: {err.strerror}") from None
    text = raw.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (ValueError, UnicodeDecodeError):
            pass
    if len(raw) == 32:
        return raw
    raise BadInput(f"the signing key {path!r} must hold 32 raw bytes or 64 hex digits, not {len(raw)} bytes")


@dataclass
class Counters:
    """What a receive loop has seen that it did not act on."""

    malformed: int = 0
    """Packets that failed to parse: bad CRC, bad length, garbage, non-finite fields."""
    rejected_unsigned: int = 0
    """Packets refused because they were unsigned (or badly signed) while signing is on."""
    ignored: int = 0
    """Well-formed messages not for us or of a type this side does not use."""
    handled: int = 0
    """Messages acted on."""
    by_reason: dict = field(default_factory=dict)

    def bad(self, reason: str) -> None:
        if "signature" in reason.lower():
            self.rejected_unsigned += 1
        else:
            self.malformed += 1
        key = reason.split(":")[0][:60]
        self.by_reason[key] = self.by_reason.get(key, 0) + 1

    def as_dict(self) -> dict:
        return {
            "malformed": self.malformed,
            "rejected_unsigned": self.rejected_unsigned,
            "ignored": self.ignored,
            "handled": self.handled,
            "by_reason": dict(self.by_reason),
        }


NETWORK_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
"""pymavlink's network address forms, each written ``SCHEME:HOST:PORT``."""


def free_port(host: str = "127.0.0.1") -> int:
    """A UDP port that nothing holds on ``host`` now: for a loopback vehicle and the bridge that
    flies it, started side by side."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def check_address(url: str, flag: str = "--connect") -> str:
    """``url`` if it is a MAVLink address we can open: ``SCHEME:HOST:PORT`` (SCHEME one of
    :data:`NETWORK_SCHEMES`, PORT in 1..65535) or a serial device ``/dev/NAME[,BAUD]`` or
    ``COMn[,BAUD]``; BadInput naming the forms otherwise.  Checked before any file is written,
    since pymavlink takes any other string for a serial port."""
    forms = f"{'|'.join(NETWORK_SCHEMES)}:HOST:PORT or a serial device /dev/NAME[,BAUD]"
    text = url.strip() if isinstance(url, str) else ""
    scheme, _, rest = text.partition(":")
    if scheme in NETWORK_SCHEMES:
        host, _, port = rest.rpartition(":")
        if host and port.isdigit() and 1 <= int(port) <= 65535 and not any(c.isspace() for c in host):
            return text
        raise BadInput(f"{flag} {url!r} is not a MAVLink address: {scheme} needs HOST:PORT with PORT in 1..65535")
    device, _, baud = text.partition(",")
    if (
        device.startswith("/dev/") and len(device) > 5 or device.upper().startswith("COM") and device[3:].isdigit()
    ) and (not baud or baud.isdigit() and int(baud) > 0):
        if device.startswith("/dev/") and not os.path.exists(device):
            raise BadInput(f"{flag} {url!r}: no serial device {device} on this machine")
        try:
            import serial  # noqa: F401  (pymavlink opens serial ports through pyserial)
        except ImportError:
            raise BadInput(f"{flag} {url!r} is a serial port, which needs pyserial: pip install pyserial") from None
        return text
    raise BadInput(f"{flag} {url!r} is not a MAVLink address; use {forms}")


def connect(url: str, source_system: int, source_component: int, signing_key: Optional[bytes], counters: Counters):
    """A pymavlink connection; with a key, every message it sends is signed and every
    unsigned or wrongly signed message it receives is refused (and counted)."""
    try:
        conn = mavutil.mavlink_connection(
            url, source_system=source_system, source_component=source_component, autoreconnect=True
        )
    except Exception as err:  # pymavlink raises bare Exceptions and OSErrors for a bad address
        raise BadInput(f"cannot open MAVLink connection {url!r}: {err}") from None
    if signing_key is not None:

        def refuse_unsigned(_mav, _msg_id):
            return False

        conn.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=refuse_unsigned)
    return conn


def receive(conn, counters: Counters):
    """Every message waiting on ``conn``, well-formed ones only; bad packets are counted.

    pymavlink's robust parser turns a bad packet into a BAD_DATA message, an invalid
    signature included; anything it raises on is counted too, so a hostile or broken sender
    cannot stop the loop.  Over UDP each datagram is parsed on its own (see _parse_datagram).
    """
    udp = isinstance(conn, mavutil.mavudp)
    messages = []
    while True:
        try:
            batch = _parse_datagram(conn, counters) if udp else _next_message(conn)
        except Exception as err:  # noqa: BLE001 - a socket or parser error is a lost packet, never a crash
            counters.bad(f"{'receive' if udp else 'parser'} error: {type(err).__name__}")
            break
        if batch is None:
            break
        for msg in batch:
            if msg.get_type() == "BAD_DATA":
                counters.bad(getattr(msg, "reason", "bad data"))
                continue
            messages.append(msg)
            if udp:
                conn.post_message(msg)  # pymavlink's own bookkeeping, which its recv_msg does
    return messages


def _next_message(conn) -> Optional[list]:
    """[the next message pymavlink's stream parser gives], or None when none is waiting."""
    msg = conn.recv_msg()
    return None if msg is None else [msg]


def _parse_datagram(conn, counters: Counters) -> Optional[list]:
    """The messages of the next datagram waiting on a UDP ``conn`` (None: none is waiting).

    pymavlink's parser keeps one byte stream across datagrams, so a garbage datagram that ends
    inside what looks like a frame swallowed the real datagrams after it: fed the realtime
    test's garbage, it lost about half the heartbeats behind it, and a flight lost its link.
    A MAVLink frame never spans UDP datagrams, so what a datagram leaves unparsed is dropped
    (and counted) before the next one is read.
    """
    data = conn.recv()
    if not data:
        return None
    if conn.first_byte:
        conn.auto_mavlink_version(data)
    try:
        parsed = conn.mav.parse_buffer(data) or []
    except Exception as err:  # noqa: BLE001 - a parser exception is a malformed packet
        counters.bad(f"parser error: {type(err).__name__}")
        parsed = []
    if conn.mav.buf_len() > 0:
        counters.bad("a datagram ended inside a frame")
    conn.mav.buf, conn.mav.buf_index, conn.mav.have_prefix_error = bytearray(), 0, False
    conn.mav.expected_length = mavutil.mavlink.HEADER_LEN_V1 + 2
    return parsed


def send_heartbeat(conn, mav_type, autopilot, base_mode, custom_mode, system_status) -> None:
    conn.mav.heartbeat_send(mav_type, autopilot, base_mode, custom_mode, system_status)
