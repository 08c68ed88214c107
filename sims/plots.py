"""The picture of one run (``run.png``), which ``gso-run`` writes at the end of every run and
``gso-report`` can draw again: the runner and the report both import this module, neither
imports the other."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import metrics as M

__all__ = ["plot_run"]


def plot_run(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """One run's picture: v with its 10-s trailing mean (and D if k is taught) over time, and the
    centre-of-mass trajectory (start, end, forward = +x). Written next to the run's
    ``metrics.json`` as ``run.png``."""
    from matplotlib.figure import Figure

    run_dir = Path(run_dir)
    ts = dict(np.load(run_dir / "timeseries.npz"))
    dt = float(ts["dt"])
    fig = Figure(figsize=(11, 3.6), layout="constrained")
    ax = fig.add_subplot(1, 3, (1, 2))
    t = np.arange(1, ts["v"].size + 1) * dt
    stride = max(1, t.size // 5000)
    ax.plot(t[::stride], ts["v"][::stride], lw=0.4, color="0.7", label="v")
    window_s = M.WINDOWS_S["10s"]
    w = max(1, int(round(window_s / dt)))
    if ts["v"].size >= w:
        tm = M.trailing_mean(ts["v"], w)
        ax.plot(t[w - 1 :: stride], tm[w - 1 :: stride], lw=1.0, label=M.trailing_label(window_s))
    if "k" in ts:
        ax.step(t[::stride], M.direction_signal(ts["k"])[::stride], "k--", lw=0.8, where="post",
                label="D = 2k − 1")
    ax.axhline(0, color="gray", lw=0.5)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("v (m/s)")
    ax.legend(fontsize=7)
    ax2 = fig.add_subplot(1, 3, 3)
    xy = ts["com_xy"]
    ax2.plot(xy[::stride, 0], xy[::stride, 1], lw=0.6)
    ax2.plot(xy[:1, 0], xy[:1, 1], "o", color="tab:green", ms=4, label="start")
    ax2.plot(xy[-1:, 0], xy[-1:, 1], "o", color="tab:red", ms=4, label="end")
    ax2.annotate("forward (+x)", xy=(0.97, 0.05), xytext=(0.62, 0.05), xycoords="axes fraction",
                 va="center", fontsize=8, arrowprops={"arrowstyle": "->"})
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("x (m)")
    ax2.set_ylabel("y (m)")
    ax2.set_title("trajectory (centre of mass)")
    ax2.legend(fontsize=7, loc="upper left")
    out = Path(path) if path is not None else run_dir / "run.png"
    fig.savefig(out, dpi=100)
    return out
