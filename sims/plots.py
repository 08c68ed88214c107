"""The picture of one run (``run.png``), which ``gso-run`` writes at the end of every run and
``gso-report`` can draw again: the runner and the report both import this module, neither
imports the other."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from . import metrics as M

__all__ = ["plot_run", "keep_layout", "kept_picture", "tick_labels", "trajectory_axes",
           "widest_tick_labels"]


def plot_run(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """One run's picture: v with its 10-s trailing mean (and D if k is taught) over time, and the
    centre-of-mass trajectory (start, end, forward = +x). Written next to the run's
    ``metrics.json`` as ``run.png``."""
    run_dir = Path(run_dir)
    ts = dict(np.load(run_dir / "timeseries.npz"))
    dt = float(ts["dt"])
    w = max(1, int(round(M.WINDOWS_S["10s"] / dt)))
    out = Path(path) if path is not None else run_dir / "run.png"
    has = ("k" in ts, ts["v"].size >= w)
    with kept_picture(("run", *has), lambda: _RunPicture(*has)) as picture:
        picture.draw(ts, dt, w, out)
    return out


class _RunPicture:
    """The figure of :func:`plot_run` for runs with or without k and the trailing mean, drawn
    again for each run (a batch's robots one after another: building the figure and its
    constrained layout cost more than drawing it)."""

    def __init__(self, has_k: bool, has_trailing: bool) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.fig = fig = Figure(figsize=(11, 3.6), layout="constrained")
        self.ax = ax = fig.add_subplot(1, 3, (1, 2))
        (self.v,) = ax.plot([], [], lw=0.4, color="0.7", label="v")
        self.trailing = ax.plot([], [], lw=1.0, label=M.trailing_label(M.WINDOWS_S["10s"]))[0] \
            if has_trailing else None
        self.d = ax.step([], [], "k--", lw=0.8, where="post", label="D = 2k − 1")[0] \
            if has_k else None
        ax.axhline(0, color="gray", lw=0.5)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("v (m/s)")
        ax.legend(fontsize=7)
        self.ax2 = ax2 = fig.add_subplot(1, 3, 3)
        self.path, self.start, self.end = trajectory_axes(ax2, "end")
        ax2.set_title("trajectory (centre of mass)")
        keep_layout(FigureCanvasAgg(fig), fitted=(ax, ax2))

    def draw(self, ts: dict[str, np.ndarray], dt: float, w: int, out: Path) -> None:
        v = ts["v"]
        t = np.arange(1, v.size + 1) * dt
        stride = max(1, t.size // 5000)
        self.v.set_data(t[::stride], v[::stride])
        if self.trailing is not None:
            tm = M.trailing_mean(v, w)
            self.trailing.set_data(t[w - 1 :: stride], tm[w - 1 :: stride])
        if self.d is not None:
            self.d.set_data(t[::stride], M.direction_signal(ts["k"])[::stride])
        xy = ts["com_xy"]
        self.path.set_data(xy[::stride, 0], xy[::stride, 1])
        self.start.set_data(xy[:1, 0], xy[:1, 1])
        self.end.set_data(xy[-1:, 0], xy[-1:, 1])
        for ax in (self.ax, self.ax2):
            ax.relim()
            ax.autoscale_view()
        self.fig.savefig(out, dpi=100)


def trajectory_axes(ax: Any, end: str, path: str | None = None,
                    bounds: tuple[tuple[float, float], tuple[float, float]] | None = None
                    ) -> tuple[Any, Any, Any]:
    """Set up ``ax`` for a centre-of-mass trajectory (x, y in m, equal aspect): its empty path
    (labelled ``path`` in the legend), start and ``end`` markers, returned as lines to fill.
    ``bounds``: the arena's fixed limits; None: limits from the data and an arrow marking the
    forward direction, +x (docs/robots.md)."""
    (line,) = ax.plot([], [], lw=0.6, **({"label": path} if path else {}))
    (start,) = ax.plot([], [], "o", color="tab:green", ms=4, label="start")
    (last,) = ax.plot([], [], "o", color="tab:red", ms=4, label=end)
    if bounds is not None:
        (x0, x1), (y0, y1) = bounds
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
    else:
        ax.annotate("forward (+x)", xy=(0.97, 0.05), xytext=(0.62, 0.05),
                    xycoords="axes fraction", va="center", fontsize=8,
                    arrowprops={"arrowstyle": "->"})
    # with fixed arena limits adjust the box ("datalim" would override the limits)
    ax.set_aspect("equal", adjustable="box" if bounds is not None else "datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=7, loc="upper left")
    return line, start, last


#: The figures drawn again (:func:`kept_picture`), one per kind and shape in a process.
_PICTURES: dict[tuple[Any, ...], Any] = {}
_LOCK = threading.Lock()


@contextmanager
def kept_picture(key: tuple[Any, ...], make: Callable[[], Any]) -> Iterator[Any]:
    """The figure kept for ``key`` in this process (``make()`` builds it on first use), held
    under one lock while it is drawn (matplotlib's artists are not thread-safe): run.png's
    figure and the recorders' heat maps and trajectories, shared by a batch's robots."""
    with _LOCK:
        picture = _PICTURES.get(key)
        if picture is None:
            picture = _PICTURES[key] = make()
        yield picture


def tick_labels() -> Any:
    """The tick labels of the figures drawn again: 0.01 … 999 as they are, other magnitudes
    scaled, their power of ten beside the axis (at most six characters: "−0.025", "−750")."""
    from matplotlib.ticker import ScalarFormatter

    plain = ScalarFormatter()
    plain.set_powerlimits((-2, 3))
    return plain


def widest_tick_labels() -> Any:
    """Tick labels wider than :func:`tick_labels` writes, with a power of ten: the labels a
    kept layout is computed for."""
    from matplotlib.ticker import FuncFormatter

    widest = FuncFormatter(lambda value, pos: "−0.0000")
    widest.get_offset = lambda: "1e−5"  # type: ignore[method-assign]
    return widest


def keep_layout(canvas: Any, fitted: Sequence[Any] = ()) -> None:
    """Compute the constrained layout of ``canvas``'s figure once and keep it: the costliest part
    of a draw, for figures drawn again with new data (run.png, the recorder's heat map and
    trajectory).

    The axes ``fitted`` (limits fitted to the data) are laid out for tick labels wider than
    :func:`tick_labels` writes, with a power of ten and a tick at each end of each axis (as the
    data's limits may put one there); then they get those labels, autoscaling and their aspect
    back. Labels of the other axes must not change width after the layout.
    """
    saved = [(a.get_aspect(), a.get_adjustable()) for a in fitted]
    for a in fitted:
        for axis in (a.xaxis, a.yaxis):
            axis.set_major_formatter(widest_tick_labels())
        a.set_aspect("auto")
        a.set_xlim(0.0, 1.0)
        a.set_ylim(0.0, 1.0)
    canvas.draw()
    canvas.figure.set_layout_engine("none")
    for a, (aspect, adjustable) in zip(fitted, saved, strict=True):
        for axis in (a.xaxis, a.yaxis):
            axis.set_major_formatter(tick_labels())
        a.set_autoscale_on(True)
        a.set_aspect(aspect, adjustable=adjustable)
