"""One small recorder for everything a run logs: ``record(key, value)``, ``dump(step)``.

TensorBoard (``torch.utils.tensorboard``) is the one backend. Tags are namespaced
(``motion/velocity``, ``guidance/rho_vk``, ``learning/tle``). Values recorded between two dumps
are averaged, so a decimated dump does not alias the signal.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Recorder", "write_json", "write_npz"]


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
    """

    def __init__(self, logdir: str | Path, step_seconds: float,
                 purge_step: int | None = None) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.logdir = Path(logdir)
        self.logdir.mkdir(parents=True, exist_ok=True)
        self.step_seconds = float(step_seconds)
        if purge_step is not None:
            _wait_for_newer_name(self.logdir)
        self._writer = SummaryWriter(log_dir=str(self.logdir), flush_secs=30, purge_step=purge_step)
        self._sums: dict[str, float] = {}
        self._counts: dict[str, int] = {}

    def record(self, key: str, value: float) -> None:
        """Add one value of scalar ``key`` (averaged with the others until the next dump)."""
        value = float(value)
        if key in self._sums:
            self._sums[key] += value
            self._counts[key] += 1
        else:
            self._sums[key] = value
            self._counts[key] = 1

    def dump(self, step: int) -> None:
        """Write the means of the recorded values at ``step`` and clear the buffer.

        All tags of one dump go into one event (one ``Summary`` with several values), which is
        several times cheaper than one ``add_scalar`` per tag.
        """
        from tensorboard.compat.proto.summary_pb2 import Summary

        values = []
        for key, total in self._sums.items():
            mean = total / self._counts[key]
            if math.isfinite(mean):
                values.append(Summary.Value(tag=key, simple_value=mean))
        if values:
            self._writer._get_file_writer().add_summary(Summary(value=values), step)
        self._sums.clear()
        self._counts.clear()

    def figure(self, key: str, fig: Any, step: int) -> None:
        """Write a matplotlib figure as an image (the figure is closed)."""
        self._writer.add_figure(key, fig, global_step=step, close=True)

    def heatmap(self, key: str, matrix: np.ndarray, step: int, title: str = "") -> None:
        """Write a matrix (e.g. the controller matrix C) as a heat map figure."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4, 3.2))
        ax = fig.add_subplot()
        lim = float(np.abs(matrix).max()) or 1.0
        im = ax.imshow(matrix, cmap="RdBu_r", vmin=-lim, vmax=lim)
        fig.colorbar(im, ax=ax)
        ax.set_xlabel("sensor")
        ax.set_ylabel("motor")
        ax.set_title(title)
        self.figure(key, fig, step)

    def trajectory(self, key: str, xy: np.ndarray, step: int,
                   bounds: tuple[tuple[float, float], tuple[float, float]] | None = None) -> None:
        """Write an (x, y) trajectory as a figure (``bounds``: ``((x0, x1), (y0, y1))`` limits)."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(4, 4))
        ax = fig.add_subplot()
        ax.plot(xy[:, 0], xy[:, 1], lw=0.6)
        ax.plot(xy[-1:, 0], xy[-1:, 1], "o", ms=4)
        if bounds is not None:
            (x0, x1), (y0, y1) = bounds
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
        # with fixed arena limits adjust the box ("datalim" would override the limits)
        ax.set_aspect("equal", adjustable="box" if bounds is not None else "datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        self.figure(key, fig, step)

    def hparams(self, hparams: Mapping[str, Any], metrics: Mapping[str, float | None]) -> None:
        """Write the final metrics against the run's hyperparameters (the HParams tab).

        Written into the same event file as the scalars (``SummaryWriter.add_hparams`` would
        open a second run directory). ``None`` metrics are left out.
        """
        from torch.utils.tensorboard.summary import hparams as hp_summary

        clean_hp = {k: _hp_value(v) for k, v in hparams.items()}
        clean_m = {
            f"hparam/{k}": float(v)
            for k, v in metrics.items()
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        }
        exp, ssi, sei = hp_summary(clean_hp, clean_m)
        fw = self._writer._get_file_writer()
        fw.add_summary(exp)
        fw.add_summary(ssi)
        fw.add_summary(sei)
        for k, v in clean_m.items():
            self._writer.add_scalar(k, v)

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


def _wait_for_newer_name(logdir: Path) -> None:
    """Event files are read in name order, and names start with the time in whole seconds: wait
    (at most 1 s) until a new file sorts after the existing ones, so its purge applies to them."""
    import time

    stamps = [int(p.name.split(".")[3]) for p in logdir.glob("events.out.tfevents.*")
              if len(p.name.split(".")) > 3 and p.name.split(".")[3].isdigit()]
    if stamps:
        while int(time.time()) <= max(stamps):
            time.sleep(0.05)


def _hp_value(v: Any) -> bool | int | float | str:
    if isinstance(v, (bool, int, float, str)):
        return v
    return str(v)
