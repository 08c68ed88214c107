"""The DEP-vs-SeMoX table of docs/dep.md from run directories of ``gso-run`` (one per row).

``python -m benchmarks.dep_table LABEL=RUN_DIR ...`` prints one Markdown row per run (its robots
``b0``, ``b1``, ... are the seeds): mean v, mean |v|, the start time, ρ(v, k) and, for runs that
switch k, the mean time after a switch until the robot follows the new direction, and the
area coverage (metrics.json, where the robot has one);
``python -m benchmarks.dep_table --plot OUT.png LABEL=RUN_DIR ...`` draws their velocities.

Start time: the guided direction's ``tts`` (sims.metrics.time_to_start: the first 10-s window
whose mean of v·D exceeds 0.2 m/s); without a teacher, the first window whose |mean v| does.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from sims import metrics as M


def _robots(run: Path) -> list[Path]:
    subs = sorted(p for p in run.glob("b[0-9]*") if (p / "timeseries.npz").exists())
    return subs or [run]


def _follow_times(v: np.ndarray, k: np.ndarray, dt: float) -> list[float]:
    """Per switch of k: seconds until the 10-s mean of v·D exceeds 0.2 (nan: not before the next)."""
    switches = np.flatnonzero(np.diff(k) != 0) + 1
    out = []
    for i, s in enumerate(switches):
        end = switches[i + 1] if i + 1 < len(switches) else len(v)
        D = M.direction_signal(k[s:end])
        t = M.time_to_start(v[s:end], dt, direction=D)
        out.append(float("nan") if t is None else t)
    return out


def row(label: str, run: Path) -> str:
    mv, mav, starts, rhos, follows, cover = [], [], [], [], [], []
    for d in _robots(run):
        ts = np.load(d / "timeseries.npz")
        v, dt = ts["v"], float(ts["dt"])
        k = ts["k"] if "k" in ts.files else None
        mv.append(v.mean())
        metrics = json.loads((d / "metrics.json").read_text()) if (d / "metrics.json").exists() else {}
        if metrics.get("area_coverage") is not None:
            cover.append(float(metrics["area_coverage"]))  # in per cent
        mav.append(np.abs(v).mean())
        if k is None or np.all(k < 0):
            t_pos, t_neg = M.time_to_start(v, dt, 1.0), M.time_to_start(v, dt, -1.0)
            t = min((x for x in (t_pos, t_neg) if x is not None), default=None)
        else:
            t = M.time_to_start(v, dt, direction=M.direction_signal(k))
        starts.append(float("nan") if t is None else t)
        if k is not None and len(np.unique(k)) > 1:
            r = M.rho_vk(v, k)
            rhos.append(float("nan") if r is None else r)
            follows.extend(_follow_times(v, k, dt))

    def ms(xs: list[float], fmt: str = "{:.2f}") -> str:
        a = np.asarray(xs, dtype=float)
        if a.size == 0:
            return "–"
        ok = a[np.isfinite(a)]
        text = "none" if ok.size == 0 else (fmt.format(ok.mean()) + (f" ± {fmt.format(ok.std())}" if ok.size > 1 else ""))
        return text + (f" ({a.size - ok.size} of {a.size} never)" if ok.size < a.size else "")

    per_seed = ", ".join(f"{x:+.2f}" for x in mv)
    return (f"| {label} | {len(mv)} | {ms(mv)} ({per_seed}) | {ms(mav)} | {ms(starts, '{:.1f}')} | "
            f"{ms(rhos)} | {ms(follows, '{:.1f}')} | {ms(cover, '{:.1f}')} |")


def plot(out: Path, runs: list[tuple[str, Path]]) -> None:
    """One panel per run: the 10-s running mean of v per seed (and D = 2k − 1 where k is set)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(runs), 1, figsize=(8, 1.9 * len(runs)), sharex=True, squeeze=False)
    for ax, (label, run) in zip(axes[:, 0], runs, strict=True):
        for d in _robots(run):
            ts = np.load(d / "timeseries.npz")
            v, dt = ts["v"], float(ts["dt"])
            w = int(round(10.0 / dt))
            mean = np.convolve(v, np.ones(w) / w, mode="valid")
            ax.plot(np.arange(mean.size) * dt + 10.0, mean, lw=0.8)
            if "k" in ts.files and d.name == "b0":
                ax.plot(np.arange(v.size) * dt, M.direction_signal(ts["k"]), "k--", lw=0.6)
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.set_ylabel("v (m/s)")
        ax.set_title(label, fontsize=9)
    axes[-1, 0].set_xlabel("t (s); 10-s running mean of v per seed, dashed: D = 2k − 1")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main(argv: list[str]) -> None:
    if argv and argv[0] == "--plot":
        plot(Path(argv[1]), [(a.rpartition("=")[0], Path(a.rpartition("=")[2])) for a in argv[2:]])
        return
    print("| run | seeds | mean v (m/s; per seed) | mean abs v | start (s) | ρ(v, k) | follow a switch (s) "
          "| coverage (%) |")
    print("|---|---|---|---|---|---|---|---|")
    for arg in argv:
        label, _, path = arg.rpartition("=")
        print(row(label, Path(path)))


if __name__ == "__main__":
    main(sys.argv[1:])
