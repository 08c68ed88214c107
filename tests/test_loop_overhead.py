"""The closed loop's cheap paths give exactly what the plain ones gave (issue 28):

- each robot's sensor noise drawn ahead in blocks is the stream of one draw per control step,
  across a block's end and through a snapshot;
- the TensorBoard records the recorder writes carry TensorBoard's own checksums (its CRC-32C
  in Python, computed here from tables), so TensorBoard reads them as its own;
- the figures drawn again with new data (the trajectory, run.png) are the pictures a new
  figure draws, whatever was drawn before; the heat map's frozen layout keeps its labels in.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from tensorboard.compat.tensorflow_stub.pywrap_tensorflow import masked_crc32c as tensorboard_crc

from sims import plots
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


@pytest.mark.parametrize("length", [0, 1, 7, 8, 9, 63, 255, 256, 257, 1000, CRC_TABLE_BYTES - 1,
                                    CRC_TABLE_BYTES, CRC_TABLE_BYTES + 1, 2 * CRC_TABLE_BYTES,
                                    3 * CRC_TABLE_BYTES + 17, 100_003])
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
    rec.heatmap("learning/C", np.arange(169.0).reshape(13, 13), 39, title="C")  # 10-100 kB
    rec.trajectory("motion/trajectory", np.cumsum(np.ones((50, 2)), 0), 39)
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
    assert len(events) >= 42  # file version, layout, 39 dumps, 2 images
    images = [v for e in events if e.HasField("summary") for v in e.summary.value if v.HasField("image")]
    assert [len(v.image.encoded_image_string) > CRC_TABLE_BYTES for v in images] == [True, True]
    got = {(e.step, v.tag): v.simple_value for e in events if e.HasField("summary")
           for v in e.summary.value if v.HasField("simple_value")}
    assert got[(10, "behaviour/1_velocity_armband")] == pytest.approx((1.0 + 1.0) / 2)
    assert got[(39, "learning/tle")] == 39.0


def _capture(rec: Recorder) -> list[np.ndarray]:
    """The images ``rec`` writes, as RGB arrays (instead of into its event file)."""
    got: list[np.ndarray] = []
    rec._writer.add_image = lambda tag, img, global_step=None, dataformats="CHW": got.append(
        np.array(img))
    return got


def _inside(fig: Any, canvas: Any, texts: list[Any]) -> None:
    """Every one of ``texts`` (non-empty) lies inside the figure."""
    renderer = canvas.get_renderer()
    for text in texts:
        if text.get_text() and text.get_visible():
            box = text.get_window_extent(renderer)
            assert box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y0 >= 0 and \
                box.y1 <= fig.bbox.height, (text.get_text(), box)


@pytest.mark.parametrize("bounds", [None, ((-2.0, 2.0), (-1.5, 1.5))])
def test_a_trajectory_drawn_after_others_is_the_one_drawn_alone(tmp_path: Path, bounds) -> None:
    """The figure is kept and drawn again; its picture of a trajectory does not depend on the
    trajectories drawn before it, and spans of about 1e-5 m to 4 km (or far from the origin) its labels
    stay inside the kept layout."""
    rng = np.random.default_rng(3)
    walk = np.cumsum(rng.normal(size=(400, 2)), 0)
    walks = [walk * s for s in (0.01, 30.0, 1.0, 1e-6, 80.0)] + [walk * 0.01 + [5000.0, -20.0]]
    rec = Recorder(tmp_path / "tb", step_seconds=0.01)
    got = _capture(rec)
    plots._PICTURES.clear()
    for xy in walks:
        rec.trajectory("t", xy, 1, bounds=bounds)
        picture = plots._PICTURES[("trajectory", bounds)]
        ax = picture.ax
        ticks = [t.label1 for axis in (ax.xaxis, ax.yaxis) for t in axis.get_major_ticks()
                 if axis.get_view_interval().min() <= t.get_loc() <= axis.get_view_interval().max()]
        _inside(picture.fig, picture.canvas, [ax.xaxis.label, ax.yaxis.label, *ticks,
                                              ax.xaxis.get_offset_text(),
                                              ax.yaxis.get_offset_text()])
    for xy, after in zip(walks, list(got), strict=True):
        plots._PICTURES.clear()
        rec.trajectory("t", xy, 1, bounds=bounds)
        np.testing.assert_array_equal(got[-1], after)
    assert not np.array_equal(got[0], got[1])  # the pictures do show their own data


def test_heatmap_labels_stay_inside_the_kept_layout(tmp_path: Path) -> None:
    """The heat map's layout is computed once; colour limits from 1e-5 to 1e6 keep the colour
    bar's labels, its offset text and the axis labels inside the figure, and a matrix drawn after
    others is the picture it gives alone."""
    rec = Recorder(tmp_path / "tb", step_seconds=0.01)
    got = _capture(rec)
    plots._PICTURES.clear()
    C = np.random.default_rng(5).normal(size=(13, 13))
    lims = (1e-5, 5.5e-4, 0.003, 0.0875, 0.7, 3.0, 45.0, 750.0, 7500.0, 3e6)
    for lim in lims:
        rec.heatmap("C", C / np.abs(C).max() * lim, 1, title="C at t = 1200 s")
        picture = plots._PICTURES[("heatmap", (13, 13))]
        bar = picture.fig.axes[1]
        _inside(picture.fig, picture.canvas, [
            bar.yaxis.label, bar.yaxis.get_offset_text(), picture.ax.xaxis.label,
            picture.ax.yaxis.label, picture.ax.title,
            *[t.label1 for t in bar.yaxis.get_major_ticks()
              if bar.get_ylim()[0] <= t.get_loc() <= bar.get_ylim()[1]]])
        renderer = picture.canvas.get_renderer()
        tick_right = max(t.label1.get_window_extent(renderer).x1 for t in bar.yaxis.get_major_ticks()
                         if t.label1.get_text())
        assert tick_right < bar.yaxis.label.get_window_extent(renderer).x0, lim  # no overlap
    plots._PICTURES.clear()
    rec.heatmap("C", C / np.abs(C).max() * 3.0, 1, title="C at t = 1200 s")
    np.testing.assert_array_equal(got[-1], got[lims.index(3.0)])


def test_run_picture_drawn_after_others_is_the_one_drawn_alone(tmp_path: Path) -> None:
    """run.png of each run (with and without k, 5 s to 20 min, speeds and distances from 0.01 to
    100) is the same whether drawn alone or after other runs' (the runner draws a batch's
    pictures one after another), its labels inside the kept layout."""
    from PIL import Image

    rng = np.random.default_rng(9)
    dirs = []
    for i, (steps, k) in enumerate(((3000, True), (1500, False), (6000, True), (1200, False),
                                    (120000, True), (500, False))):
        d = tmp_path / f"r{i}"
        d.mkdir()
        arrays = {"dt": 0.01, "v": rng.normal(size=steps) * 10.0 ** (i - 2),
                  "com_xy": np.cumsum(rng.normal(size=(steps, 2)), 0) * 10.0 ** (i - 2)}
        if k:
            arrays["k"] = (np.arange(steps) // 1000 % 2).astype(np.int8)
        np.savez(d / "timeseries.npz", **arrays)
        dirs.append(d)
    plots._PICTURES.clear()
    after = []
    for d in dirs:
        after.append(np.asarray(Image.open(plots.plot_run(d))))
        with np.load(d / "timeseries.npz") as z:
            picture = plots._PICTURES[("run", "k" in z, z["v"].size >= 1000)]  # k, a 10-s mean
        texts = [picture.ax.title, picture.ax2.title]
        for ax in (picture.ax, picture.ax2):
            for axis in (ax.xaxis, ax.yaxis):
                lo, hi = sorted(axis.get_view_interval())
                texts += [axis.label, axis.get_offset_text(),
                          *[t.label1 for t in axis.get_major_ticks() if lo <= t.get_loc() <= hi]]
        _inside(picture.fig, picture.fig.canvas, texts)
    for d, want in zip(dirs, after, strict=True):
        plots._PICTURES.clear()
        np.testing.assert_array_equal(np.asarray(Image.open(plots.plot_run(d, d / "alone.png"))), want)
