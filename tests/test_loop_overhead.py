"""The closed loop's cheap paths give exactly what the plain ones gave (issue 28):

- each robot's sensor noise drawn ahead in blocks is the stream of one draw per control step,
  across a block's end and through a snapshot;
- the TensorBoard records the recorder writes carry TensorBoard's own checksums (its CRC-32C
  in Python, computed here from tables), so TensorBoard reads them as its own.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from tensorboard.compat.tensorflow_stub.pywrap_tensorflow import masked_crc32c as tensorboard_crc

from sims.robots import Armband
from sims.runner.recorder import CRC_TABLE_BYTES, Recorder, masked_crc32c


def test_noise_drawn_ahead_is_one_draw_per_step() -> None:
    robot = Armband(segments=5, batch_size=3)
    robot.reset(seed=7)  # the first observation takes the first step's draws
    own = [np.random.default_rng(7 + b) for b in range(3)]
    want = [np.stack([g.uniform(-1.0, 1.0, 5) for g in own]) for _ in range(251)]
    got = [robot._draws[:, 0]] + [robot._uniform() for _ in range(250)]  # past two blocks' ends
    np.testing.assert_array_equal(np.stack(got), np.stack(want))
    robot.close()


def test_noise_drawn_ahead_through_a_snapshot() -> None:
    robot = Armband(segments=5, batch_size=2)
    robot.reset(seed=1)
    for _ in range(60):
        robot._uniform()
    snap = robot.get_physics_state()
    first = np.stack([robot._uniform() for _ in range(80)])  # crosses the block's end
    robot.set_physics_state(snap)
    again = np.stack([robot._uniform() for _ in range(80)])
    np.testing.assert_array_equal(first, again)
    robot.close()


@pytest.mark.parametrize("length", [0, 1, 7, 8, 9, 63, 255, 256, 257, 1000, CRC_TABLE_BYTES,
                                    CRC_TABLE_BYTES + 1])
def test_checksum_is_tensorboards(length: int) -> None:
    data = np.random.default_rng(length).integers(0, 256, length, dtype=np.uint8).tobytes()
    assert masked_crc32c(data) == tensorboard_crc(data)
    assert masked_crc32c(b"\xff" * length) == tensorboard_crc(b"\xff" * length)


def test_recorder_records_carry_tensorboards_checksums(tmp_path: Path) -> None:
    rec = Recorder(tmp_path / "tb", step_seconds=0.01, robot="armband")
    for step in range(1, 40):
        rec.record_many(["behaviour/velocity", "learning/tle"], [0.1 * step, float(step)])
        rec.record("behaviour/velocity", 1.0)  # averaged with the value before
        rec.dump(step)
    rec.close()
    (path,) = (tmp_path / "tb").glob("events.out.tfevents.*")
    from tensorboard.compat.proto.event_pb2 import Event

    blob, at, events = path.read_bytes(), 0, []
    while at < len(blob):
        header = blob[at:at + 8]
        (n,) = struct.unpack("<Q", header)
        (head_crc,) = struct.unpack("<I", blob[at + 8:at + 12])
        data = blob[at + 12:at + 12 + n]
        (data_crc,) = struct.unpack("<I", blob[at + 12 + n:at + 16 + n])
        assert head_crc == tensorboard_crc(header) and data_crc == tensorboard_crc(data)
        events.append(Event.FromString(data))
        at += 16 + n
    assert len(events) >= 40  # file version, layout, 39 dumps
    got = {(e.step, v.tag): v.simple_value for e in events if e.HasField("summary")
           for v in e.summary.value if v.HasField("simple_value")}
    assert got[(10, "behaviour/1_velocity_armband")] == pytest.approx((1.0 + 1.0) / 2)
    assert got[(39, "learning/tle")] == 39.0
