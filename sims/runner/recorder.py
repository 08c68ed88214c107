"""One small recorder for everything a run logs: ``record(key, value)``, ``dump(step)``.

TensorBoard (``torch.utils.tensorboard``) is the one backend. The loop records measures by key
(``behaviour/velocity``, ``guidance/k``, ``learning/tle``) and the recorder writes each under its
TensorBoard tag (:func:`tag`; docs/monitoring.md lists them): TensorBoard sorts a group's charts
by name, so the behaviour tags are numbered in the order the README promises (v, ρ(v, k),
coverage), and the velocity tags name the robot kind, so that runs of an ARMBAND (≈ 0.1 m/s) and
a TWOWHEELED (± 2 m/s) under one log dir get a chart, and an axis, each.
Values recorded between two dumps are averaged, so a decimated dump does not alias the signal.
Each run also writes a Custom Scalars layout (:func:`layout_for`: behaviour first, learning last)
and, at its end, one HParams session over the fixed columns :data:`HPARAM_COLUMNS` and
:data:`METRIC_COLUMNS`, the same for every robot and experiment.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: The HParams table's hyperparameter columns and each one's type: ``str``, ``int`` or ``float``.
#: Every run lists all of them; a value that does not apply to a run is left empty. The
#: dashboard prints every number with five significant digits (a seed of 7 as ``7.0000``), so
#: the integer columns are written as strings of their integer value (``7``, ``-1``); only the
#: real-valued ones are numbers.
HPARAM_COLUMNS: dict[str, type] = {
    "experiment": str, "robot": str, "engine": str, "segments": int, "controller": str,
    "teacher": str, "k": int, "k_sequence": str, "switch_every": int,
    "connections": int, "gamma": float, "seed": int, "duration": float,
}
#: The columns the HParams tab lists first and shows by default (its first five): marked as
#: "differs" (the values that usually tell runs apart), which sorts them ahead of the others.
HPARAM_FIRST = ("experiment", "gamma", "k", "robot", "seed")
#: The HParams table's metric columns (keys of metrics.json that are measures of the run).
METRIC_COLUMNS = ("mean_v", "mean_abs_v", "rho_vk", "area_coverage", "dist", "tts",
                  "mean_abs_omega_z", "sim_seconds", "realtime_factor")
#: The tag prefix of the final metrics (one point per run, read by the HParams tab only: it is
#: left out of :data:`LAYOUT`, and its name sorts after the live groups in the Scalars and
#: Time Series dashboards).
FINAL_TAG = "~final/"
#: The TensorBoard tags of the loop's keys that are not written as they are (:func:`tag`):
#: numbered so that the behaviour group sorts as v, ρ(v, k), coverage; ``{robot}``: the kind.
TAGS = {
    "behaviour/velocity": "behaviour/1_velocity_{robot}",
    "behaviour/rho_vk": "behaviour/2_rho_vk",
    "behaviour/area_coverage": "behaviour/3_area_coverage",
    "motion/v_trailing_10s": "motion/v_trailing_10s_{robot}",
    "motion/v_trailing_1min": "motion/v_trailing_1min_{robot}",
}


def tag(key: str, robot: str = "") -> str:
    """The TensorBoard tag of the loop's ``key`` for a run of robot kind ``robot`` (the HParams
    ``robot``: ``armband``, ``twowheeled``): ``behaviour/velocity`` -> ``behaviour/1_velocity_armband``
    (``behaviour/1_velocity`` without a kind); a key not in :data:`TAGS` is its own tag."""
    name = TAGS.get(key, key)
    return name.format(robot=robot) if robot else name.replace("_{robot}", "")


def layout_for(robot: str = "") -> dict[str, dict[str, list[Any]]]:
    """The Custom Scalars layout of a run of robot kind ``robot`` (:data:`LAYOUT` with its tags,
    :func:`tag`). TensorBoard merges the layouts of all runs, chart by chart: runs of two kinds
    get a velocity chart each, runs of one kind share one."""
    return {cat: {title.format(robot=robot or "all robots"):
                  [kind, [tag(k, robot) for k in keys]] for title, (kind, keys) in charts.items()}
            for cat, charts in LAYOUT.items()}


#: The Custom Scalars layout over the loop's keys (:func:`layout_for` gives a run's own): one
#: chart per entry, what the robot does first.
LAYOUT: dict[str, dict[str, list[Any]]] = {
    "behaviour and guidance": {
        "velocity v (m/s) of {robot}: per dump, 10-s and 1-min trailing means":
            ["Multiline", ["behaviour/velocity", "motion/v_trailing_10s", "motion/v_trailing_1min"]],
        "ρ(v, k) so far (switching k)": ["Multiline", ["behaviour/rho_vk"]],
        "area coverage (% of the arena's boxes)": ["Multiline", ["behaviour/area_coverage"]],
        "k (cross-motor shift)": ["Multiline", ["guidance/k"]],
    },
    "motion": {
        "|ω_z| (rad/s)": ["Multiline", ["motion/abs_omega_z"]],
        "share of control steps at the speed cap": ["Multiline", ["motion/speed_cap_share"]],
        "largest closure gap (m)": ["Multiline", ["motion/closure_gap"]],
        "γ (guidance factor)": ["Multiline", ["guidance/gamma"]],
    },
    "learning": {
        "time-loop error and prediction error": ["Multiline", ["learning/tle", "learning/prediction_error"]],
        "norms of C and A": ["Multiline", ["learning/norm_C", "learning/norm_A"]],
    },
}

__all__ = ["Recorder", "write_json", "write_npz", "HPARAM_COLUMNS", "METRIC_COLUMNS", "FINAL_TAG",
           "LAYOUT", "TAGS", "tag", "layout_for"]


def write_json(path: Path, obj: Any) -> None:
    """``obj`` as indented JSON, written to ``path.tmp`` and moved onto ``path`` (atomic)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def write_npz(path: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """``arrays`` as a compressed ``.npz``, written to ``path.tmp`` and moved onto ``path``."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez_compressed(f, allow_pickle=False, **arrays)
    os.replace(tmp, path)


class Recorder:
    """Buffers scalars and writes them to TensorBoard on ``dump``.

    Args:
        logdir: Directory for the event files (created).
        step_seconds: Seconds per step (the control period); the TensorBoard step is the control
            step and the wall time axis is left to TensorBoard.
        purge_step: Resuming a run: TensorBoard drops the events of earlier files at steps
            ``>= purge_step`` (written after the checkpoint the run resumes from).
        robot: The robot kind (the HParams ``robot``: ``armband``, ``twowheeled``), named by the
            velocity tags (:func:`tag`) and the layout's velocity chart; ``""``: none.
    """

    def __init__(self, logdir: str | Path, step_seconds: float,
                 purge_step: int | None = None, robot: str = "") -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.logdir = Path(logdir)
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.step_seconds = float(step_seconds)
        self.robot = str(robot)
        self._tags = {key: tag(key, self.robot) for key in TAGS}
        if purge_step is not None:
            _wait_for_newer_name(self.logdir)
        self._writer = SummaryWriter(log_dir=str(self.logdir), flush_secs=30, purge_step=purge_step)
        _fast_records(self._writer)
        self._sums: dict[str, float] = {}
        self._counts: dict[str, int] = {}
        if purge_step is None:
            self.layout()

    def record(self, key: str, value: float) -> None:
        """Add one value of scalar ``key`` (averaged with the others until the next dump; written
        under its tag, :func:`tag`)."""
        self.record_many([key], [value])

    def record_many(self, keys: list[str], values: list[float]) -> None:
        """:meth:`record` of each key with its value, in order."""
        sums, counts = self._sums, self._counts
        for key, value in zip(keys, values, strict=True):
            value = float(value)
            if key in sums:
                sums[key] += value
                counts[key] += 1
            else:
                sums[key] = value
                counts[key] = 1

    def dump(self, step: int) -> None:
        """Write the means of the recorded values at ``step`` and clear the buffer.

        All tags of one dump go into one event (one ``Summary`` with several values), which is
        several times cheaper than one ``add_scalar`` per tag.
        """
        from tensorboard.compat.proto.summary_pb2 import Summary

        summary = Summary()
        tags, counts = self._tags, self._counts
        for key, total in self._sums.items():
            mean = total / counts[key]
            if math.isfinite(mean):
                summary.value.add(tag=tags.get(key, key), simple_value=mean)
        if summary.value:
            self._writer._get_file_writer().add_summary(summary, step)
        self._sums.clear()
        self._counts.clear()

    def image(self, key: str, rgb: np.ndarray, step: int) -> None:
        """Write an RGB image, [H, W, 3] uint8."""
        self._writer.add_image(key, rgb, global_step=step, dataformats="HWC")

    def heatmap(self, key: str, matrix: np.ndarray, step: int, title: str = "") -> None:
        """Write a matrix (e.g. the controller matrix C, motors x sensors) as a heat map figure:
        integer index ticks, rows labelled "motor i", columns "sensor j"."""
        from sims.plots import kept_picture

        matrix = np.asarray(matrix, dtype=np.float64)
        with kept_picture(("heatmap", matrix.shape), lambda: _Heatmap(matrix.shape)) as picture:
            rgb = picture.draw(matrix, title)
        self.image(key, rgb, step)

    def trajectory(self, key: str, xy: np.ndarray, step: int,
                   bounds: tuple[tuple[float, float], tuple[float, float]] | None = None) -> None:
        """Write an (x, y) trajectory as a figure (``bounds``: ``((x0, x1), (y0, y1))`` limits).

        Start and end are marked; without ``bounds`` (a robot on an open floor, the ARMBAND)
        an arrow marks its forward direction, +x (docs/robots.md).
        """
        if bounds is not None:
            bounds = ((float(bounds[0][0]), float(bounds[0][1])),
                      (float(bounds[1][0]), float(bounds[1][1])))
        from sims.plots import kept_picture

        with kept_picture(("trajectory", bounds), lambda: _Trajectory(bounds)) as picture:
            rgb = picture.draw(np.asarray(xy, dtype=np.float64))
        self.image(key, rgb, step)

    def layout(self) -> None:
        """Write the run's Custom Scalars layout (:func:`layout_for`; once per event file)."""
        self._writer.add_custom_scalars(layout_for(self.robot))

    def hparams(self, hparams: Mapping[str, Any], metrics: Mapping[str, Any]) -> None:
        """Write the run's HParams session: the hyperparameters against the final metrics.

        Every run declares the same columns (:data:`HPARAM_COLUMNS`, :data:`METRIC_COLUMNS`),
        so runs of different robots and experiments under one log dir share one table; a value
        that is missing or ``None`` is an empty cell. The metric values are written as one
        scalar each under :data:`FINAL_TAG`, where the HParams tab reads them.

        Raises:
            ValueError: A key of ``hparams`` is not one of :data:`HPARAM_COLUMNS`, or the value
                of an integer column is not a whole number.
        """
        import time

        from tensorboard.plugins.hparams import api_pb2, metadata
        from tensorboard.plugins.hparams import plugin_data_pb2 as pd

        unknown = sorted(set(hparams) - set(HPARAM_COLUMNS))
        if unknown:
            raise ValueError(f"Invalid hparams keys: {unknown} (allowed: {list(HPARAM_COLUMNS)})")
        experiment = api_pb2.Experiment(
            hparam_infos=[api_pb2.HParamInfo(name=k, type=api_pb2.DATA_TYPE_FLOAT64 if kind is float
                                             else api_pb2.DATA_TYPE_STRING,
                                             differs=k in HPARAM_FIRST)
                          for k, kind in HPARAM_COLUMNS.items()],
            metric_infos=[api_pb2.MetricInfo(name=api_pb2.MetricName(tag=FINAL_TAG + k),
                                             display_name=k) for k in METRIC_COLUMNS],
        )
        # an empty group name: every run is its own row, named by its run directory
        start = pd.SessionStartInfo(start_time_secs=time.time())
        for k, v in hparams.items():
            if v is None:
                continue
            kind = HPARAM_COLUMNS[k]
            if kind is float:
                start.hparams[k].number_value = float(v)
            elif kind is int:
                if isinstance(v, bool) or float(v) != int(float(v)):
                    raise ValueError(f"Invalid hparams {k}={v!r} (allowed: a whole number)")
                start.hparams[k].string_value = str(int(float(v)))
            else:
                start.hparams[k].string_value = str(v)
        self._hp_event(pd.HParamsPluginData(experiment=experiment), metadata.EXPERIMENT_TAG)
        self._hp_event(pd.HParamsPluginData(session_start_info=start), metadata.SESSION_START_INFO_TAG)
        for k in METRIC_COLUMNS:
            v = metrics.get(k)
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                self._writer.add_scalar(FINAL_TAG + k, float(v))
        end = pd.SessionEndInfo(status=api_pb2.STATUS_SUCCESS, end_time_secs=time.time())
        self._hp_event(pd.HParamsPluginData(session_end_info=end), metadata.SESSION_END_INFO_TAG)

    def _hp_event(self, data: Any, tag: str) -> None:
        """One HParams plugin summary (``data``: an ``HParamsPluginData``) under ``tag``."""
        from tensorboard.compat.proto.summary_pb2 import Summary
        from tensorboard.plugins.hparams import metadata

        summary = Summary()
        summary.value.add(tag=tag, metadata=metadata.create_summary_metadata(data),
                          tensor=metadata.NULL_TENSOR)
        self._writer._get_file_writer().add_summary(summary)

    def flush(self) -> None:
        """Flush the event file."""
        self._writer.flush()

    def close(self) -> None:
        """Flush and close the event file."""
        self._writer.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Heatmap:
    """The heat map figure of :meth:`Recorder.heatmap` for matrices of one shape, drawn again for
    each matrix: building a figure (axes, ticks, colour bar) and its constrained layout cost more
    than drawing it, and a run draws one per robot every ``figure_every`` simulated seconds."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import MaxNLocator

        from sims.plots import keep_layout, tick_labels, widest_tick_labels

        self.fig = Figure(figsize=(4.4, 3.6), layout="constrained")
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = ax = self.fig.add_subplot()
        self.im = ax.imshow(np.zeros(shape), cmap="RdBu_r", vmin=-1.0, vmax=1.0)
        bar = self.fig.colorbar(self.im, ax=ax, label="value (unitless)")
        for axis, n in ((ax.xaxis, shape[1]), (ax.yaxis, shape[0])):
            if n <= 16:
                axis.set_ticks(range(n))
            else:
                axis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("sensor j")
        ax.set_ylabel("motor i")
        # the kept layout is computed for colour-bar labels wider than those written after it
        bar.formatter = widest_tick_labels()
        ax.set_title("C at t = 00000 s", fontsize=9)
        keep_layout(self.canvas)
        bar.formatter = tick_labels()

    def draw(self, matrix: np.ndarray, title: str) -> np.ndarray:
        """The figure of ``matrix`` (colour limits ± its largest magnitude), RGB [H, W, 3]."""
        lim = float(np.abs(matrix).max()) or 1.0
        self.im.set_data(matrix)
        self.im.set_clim(-lim, lim)
        self.ax.set_title(title, fontsize=9)
        return _render(self.canvas)


class _Trajectory:
    """The trajectory figure of :meth:`Recorder.trajectory` for one ``bounds`` (None: limits
    from the data), drawn again for each trajectory (as :class:`_Heatmap`)."""

    def __init__(self, bounds: tuple[tuple[float, float], tuple[float, float]] | None) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from sims.plots import keep_layout, trajectory_axes

        self.fig = Figure(figsize=(4.4, 4), layout="constrained")
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = ax = self.fig.add_subplot()
        self.path, self.start, self.now = trajectory_axes(ax, "now", "centre of mass", bounds)
        self.bounds = bounds
        # the kept layout: with the arena's limits the tick labels are fixed
        keep_layout(self.canvas, fitted=(ax,) if bounds is None else ())

    def draw(self, xy: np.ndarray) -> np.ndarray:
        """The figure of the trajectory ``xy`` [n, 2], RGB [H, W, 3]."""
        self.path.set_data(xy[:, 0], xy[:, 1])
        self.start.set_data(xy[:1, 0], xy[:1, 1])
        self.now.set_data(xy[-1:, 0], xy[-1:, 1])
        if self.bounds is None:
            self.ax.relim()
            self.ax.autoscale_view()
        return _render(self.canvas)


def _render(canvas: Any) -> np.ndarray:
    """Draw a figure's Agg canvas; its pixels as RGB [H, W, 3] uint8 (a copy)."""
    canvas.draw()
    return np.array(np.asarray(canvas.buffer_rgba())[:, :, :3])


#: The block of bytes whose checksum :func:`masked_crc32c` computes from its tables in one go;
#: longer records (figures) are chained from such blocks.
CRC_TABLE_BYTES = 4096

_CRC_TABLES: tuple[np.ndarray, np.ndarray] | None = None
_CRC_ROWS: dict[int, np.ndarray] = {}


def _crc_tables() -> tuple[np.ndarray, np.ndarray]:
    """CRC-32C (Castagnoli) is linear over GF(2): the register after ``L`` bytes is ``Z[L]`` (the
    initial value run through ``L`` zero bytes) XOR, over the bytes, ``T[k, byte]`` (the byte run
    from a zero register through the ``k`` bytes after it). Both tables, ``k, L <`` 4096."""
    global _CRC_TABLES
    if _CRC_TABLES is None:
        from tensorboard.compat.tensorflow_stub.pywrap_tensorflow import CRC_TABLE

        table = np.array(CRC_TABLE, dtype=np.uint32)
        n = CRC_TABLE_BYTES
        T = np.empty((n, 256), dtype=np.uint32)
        T[0] = table  # one byte b from a zero register: table[b]
        for k in range(1, n):  # then one zero byte more
            T[k] = table[T[k - 1] & 0xFF] ^ (T[k - 1] >> 8)
        Z = np.empty(n + 1, dtype=np.uint32)
        z = 0xFFFFFFFF
        for L in range(n + 1):
            Z[L] = z
            z = int(table[z & 0xFF]) ^ (z >> 8)
        _CRC_TABLES = (T, Z)
    return _CRC_TABLES


def _crc_advance() -> np.ndarray:
    """[4, 256]: row j, entry v: the register ``v << 8j`` run through :data:`CRC_TABLE_BYTES`
    zero bytes. The map is linear, so a register ``r`` comes out as the XOR of its four bytes'
    entries (:func:`masked_crc32c` chains blocks of that many bytes with it)."""
    global _CRC_ADVANCE
    if _CRC_ADVANCE is None:
        from tensorboard.compat.tensorflow_stub.pywrap_tensorflow import CRC_TABLE

        table = np.array(CRC_TABLE, dtype=np.uint32)
        bits = np.left_shift(np.uint32(1), np.arange(32, dtype=np.uint32))  # one register a bit
        for _ in range(CRC_TABLE_BYTES):
            bits = table[bits & 0xFF] ^ (bits >> 8)
        v = np.arange(256, dtype=np.uint32)
        out = np.zeros((4, 256), dtype=np.uint32)
        for j in range(4):
            for i in range(8):
                out[j] ^= np.where((v >> i) & 1 == 1, bits[8 * j + i], np.uint32(0))
        _CRC_ADVANCE = out
    return _CRC_ADVANCE


_CRC_ADVANCE: np.ndarray | None = None


def _crc_rows(L: int) -> np.ndarray:
    """The flat index into :func:`_crc_tables`' ``T`` of row k = L − 1 − i for byte i of ``L``
    bytes (kept per length: records repeat lengths)."""
    at = _CRC_ROWS.get(L)
    if at is None:
        at = _CRC_ROWS[L] = np.arange(L - 1, -1, -1, dtype=np.intp) * 256
    return at


def masked_crc32c(data: bytes) -> int:
    """TensorBoard's record checksum (``masked_crc32c`` of its TensorFlow stub, a loop over the
    bytes in Python) from :func:`_crc_tables`, the same value in a few numpy operations: the
    bytes before the last whole blocks of :data:`CRC_TABLE_BYTES` from the tables, then each
    block's register run on through it (:func:`_crc_advance`) and XORed with its bytes' part."""
    T, Z = _crc_tables()
    n = CRC_TABLE_BYTES
    raw = np.frombuffer(data, dtype=np.uint8)
    L = len(raw) % n  # the head: the bytes before the whole blocks
    flat = T.ravel()
    reg = int(Z[L])
    if L:
        reg ^= int(np.bitwise_xor.reduce(flat.take(_crc_rows(L) + raw[:L])))
    if len(raw) > L:
        blocks = np.bitwise_xor.reduce(flat.take(_crc_rows(n) + raw[L:].reshape(-1, n)), axis=1)
        A = _crc_advance()
        for part in blocks.tolist():
            reg = int(A[0, reg & 0xFF] ^ A[1, (reg >> 8) & 0xFF] ^ A[2, (reg >> 16) & 0xFF]
                      ^ A[3, reg >> 24]) ^ part
    x = reg ^ 0xFFFFFFFF
    return (((x >> 15) | (x << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def _fast_records(writer: Any) -> None:
    """``writer``'s records written as TensorBoard writes them, byte for byte, at a tenth of the
    cost: the checksums by :func:`masked_crc32c` (TensorBoard's loops over the bytes in Python),
    and each record in one unbuffered write to a file kept open (TensorBoard's local file opens,
    appends to and closes the file per record). At 16 robots and a dump every 10 steps the two
    cost about 1 ms per dump in the writers' threads, holding the interpreter."""
    import struct

    try:
        record_writer = writer._get_file_writer().event_writer._async_writer._writer
        path = record_writer._writer.filename
    except AttributeError:  # another TensorBoard's writer: left as it is (slower, the same file)
        return
    handle: list[Any] = []  # opened by the writer's thread at its first record from here on
    close = record_writer.close

    heads: dict[int, bytes] = {}  # per record length: the length and its checksum

    def write(data: bytes) -> None:
        if not handle:
            handle.append(open(path, "ab", buffering=0))  # noqa: SIM115 - closed in close()
        head = heads.get(len(data))
        if head is None:
            header = struct.pack("<Q", len(data))
            head = heads[len(data)] = header + struct.pack("<I", masked_crc32c(header))
        handle[0].write(head + data + struct.pack("<I", masked_crc32c(data)))

    def closed() -> None:
        if handle:
            handle.pop().close()
        close()

    record_writer.write = write  # the instance the writer's thread holds
    record_writer.close = closed


def _wait_for_newer_name(logdir: Path) -> None:
    """Event files are read in name order, and names start with the time in whole seconds: wait
    (at most 1 s) until a new file sorts after the existing ones, so its purge applies to them."""
    import time

    stamps = [int(p.name.split(".")[3]) for p in logdir.glob("events.out.tfevents.*")
              if len(p.name.split(".")) > 3 and p.name.split(".")[3].isdigit()]
    if stamps:
        while int(time.time()) <= max(stamps):
            time.sleep(0.05)
