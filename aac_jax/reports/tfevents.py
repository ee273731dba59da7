"""TensorBoard scalar logs, written without TensorBoard or tensorboardX.

A run's ``tensorboard/`` folder holds one event file: TFRecord frames, each a serialised
``Event`` protocol buffer (``tensorboard/compat/proto/event.proto``). Scalars are all we
write, so the few protobuf fields they need are encoded here. tensorboardX imports torch
whenever torch is installed (about 2.7 s of every ``aac-jax train`` or ``sweep`` that wrote
its logs through it); this module imports nothing beyond the standard library.
"""

from __future__ import annotations

import os
import socket
import struct
import time
from typing import BinaryIO, Optional

_CRC32C_POLY = 0x82F63B78  # Castagnoli, reflected: TFRecord's checksum


def _crc32c_table() -> tuple:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ (_CRC32C_POLY if crc & 1 else 0)
        table.append(crc)
    return tuple(table)


_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    crc = 0xFFFFFFFF
    for byte in data:
        crc = _TABLE[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def masked_crc32c(data: bytes) -> int:
    """TFRecord's masked checksum (a rotation and an offset, so CRCs of CRCs stay well spread)."""
    crc = crc32c(data)
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        low, value = value & 0x7F, value >> 7
        out.append(low | (0x80 if value else 0))
        if not value:
            return bytes(out)


def _length_delimited(field: int, payload: bytes) -> bytes:
    return _varint(field << 3 | 2) + _varint(len(payload)) + payload


def scalar_event(tag: str, value: float, step: int, wall_time: float) -> bytes:
    """Event{wall_time, step, summary: Summary{value: [Value{tag, simple_value}]}}, serialised."""
    if step < 0:
        raise ValueError(f"step must be >= 0, got {step}")
    summary_value = _length_delimited(1, tag.encode()) + b"\x15" + struct.pack("<f", value)
    summary = _length_delimited(1, summary_value)
    return b"\x09" + struct.pack("<d", wall_time) + b"\x10" + _varint(int(step)) + _length_delimited(5, summary)


def version_event(wall_time: float) -> bytes:
    """The first event of every file: Event{wall_time, file_version: "brain.Event:2"}."""
    return b"\x09" + struct.pack("<d", wall_time) + _length_delimited(3, b"brain.Event:2")


def frame(record: bytes) -> bytes:
    """One TFRecord: length, its masked CRC, the record, the record's masked CRC."""
    header = struct.pack("<Q", len(record))
    return header + struct.pack("<I", masked_crc32c(header)) + record + struct.pack("<I", masked_crc32c(record))


class ScalarWriter:
    """``add_scalar(tag, value, step)`` into a new event file in ``directory`` (made if needed)."""

    def __init__(self, directory: str):
        os.makedirs(directory, exist_ok=True)
        now = time.time()
        name = f"events.out.tfevents.{int(now)}.{socket.gethostname()}.{os.getpid()}"
        self.path = os.path.join(directory, name)
        self._file: Optional[BinaryIO] = open(self.path, "wb")
        self._file.write(frame(version_event(now)))

    def add_scalar(self, tag: str, value: float, step: int) -> None:
        self._file.write(frame(scalar_event(tag, float(value), int(step), time.time())))

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "ScalarWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
