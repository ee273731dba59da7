"""aac_jax/reports/tfevents.py writes event files that TensorBoard's own protobuf schema reads back
(tensorboardX's generated event_pb2 and its checksum are the reference), and a run writes its
logs without importing tensorboardX or torch."""

import glob
import math
import os
import struct
import subprocess
import sys

import numpy as np
import pytest

from aac_jax.reports import tfevents


def test_crc32c_is_castagnoli():
    assert tfevents.crc32c(b"123456789") == 0xE3069283  # the standard check value of CRC-32C
    from tensorboardX.record_writer import masked_crc32c

    for data in (b"", b"a", bytes(range(256)) * 3):
        assert tfevents.masked_crc32c(data) == masked_crc32c(data)


def read_records(path):
    """Every record of a TFRecord file, each frame's two checksums verified."""
    from tensorboardX.record_writer import masked_crc32c

    records, data = [], open(path, "rb").read()
    while data:
        header, (header_crc,) = data[:8], struct.unpack("<I", data[8:12])
        (length,) = struct.unpack("<Q", header)
        record, (record_crc,) = data[12 : 12 + length], struct.unpack("<I", data[12 + length : 16 + length])
        assert header_crc == masked_crc32c(header) and record_crc == masked_crc32c(record)
        records.append(record)
        data = data[16 + length :]
    return records


def test_scalars_read_back_through_tensorboards_schema(tmp_path):
    from tensorboardX.proto.event_pb2 import Event

    written = [("train/critic_loss", 0.25, 0), ("eval/PID(1.3,0.1,0.1)/steady_state_error", 1e-3, 1000),
               ("train/alpha", float("nan"), 2**40)]  # fmt: skip
    with tfevents.ScalarWriter(str(tmp_path / "tb")) as writer:
        for tag, value, step in written:
            writer.add_scalar(tag, value, step)
    (path,) = glob.glob(str(tmp_path / "tb" / "events.out.tfevents.*"))
    events = [Event.FromString(r) for r in read_records(path)]
    assert events[0].file_version == "brain.Event:2" and events[0].wall_time > 0
    for event, (tag, value, step) in zip(events[1:], written, strict=True):
        (got,) = event.summary.value
        assert (got.tag, event.step) == (tag, step)
        if math.isnan(value):
            assert math.isnan(got.simple_value)
        else:
            assert got.simple_value == np.float32(value)


def test_a_negative_step_is_refused(tmp_path):
    with tfevents.ScalarWriter(str(tmp_path)) as writer, pytest.raises(ValueError, match="step must be >= 0"):
        writer.add_scalar("x", 1.0, -1)


def test_writing_a_runs_logs_imports_neither_tensorboardx_nor_torch(tmp_path):
    script = (
        "import sys, numpy as np\n"
        "from aac_jax.run import results\n"
        "from aac_jax.core import evaluate\n"
        "arrays = {k: np.ones((2, 3)) for k in results.RUN_FIELDS + ('critic_loss',)}\n"
        "arrays.update({'eval_' + k: np.ones((2, 3, 1, 4)) for k in evaluate.METRICS})\n"
        f"results.write_tensorboard({str(tmp_path)!r}, arrays, [1, 2, 3], [(1.0, 0.0, 0.0, 0.1)])\n"
        "print(sorted(m for m in ('torch', 'tensorboardX') if m in sys.modules))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "[]"
    assert os.listdir(tmp_path / "tensorboard")
