"""The "Your own robot" measurements of docs/robots.md: table rows, trajectory figure and GIF of
model-file robots (``robot=model``) from ``gso-run`` run directories.

    python -m benchmarks.model_robots LABEL=RUN_DIR ...             # one Markdown row per run
    python -m benchmarks.model_robots --plot OUT.png LABEL=RUN_DIR ...   # the robots' paths
    python -m benchmarks.model_robots --rho RUN_K1 RUN_K0               # ρ(v, k) of two maps
    python -m benchmarks.model_robots --gif OUT.gif SECONDS OVERRIDE ... # a clip of one robot

A run directory holds one robot (``metrics.json``) or a batch (``b0``, ``b1``, ...: the seeds).
Each row gives, over the seeds, the mean of v (the centre of mass's speed along the root's +x),
mean |v|, ``dist`` (∫ v dt, m), the straight-line displacement of the centre of mass from its start
(m) and the area coverage (per cent of the 20 m × 20 m floor's boxes), each as mean ± spread
(half the range) and the seeds' values. The GIF runs ``gso-run``'s robot, agent and teacher for
``SECONDS`` simulated seconds and draws robot 0 (the engine's renderer) in the last 6 s, 4 frames/s.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np


def _robots(run: Path) -> list[Path]:
    subs = sorted(p for p in run.glob("b[0-9]*") if (p / "timeseries.npz").exists())
    return subs or [run]


def _stat(values: list[float], fmt: str) -> str:
    a = np.asarray(values, dtype=float)
    if a.size == 0 or not np.isfinite(a).any():
        return "n/a"
    spread = (np.nanmax(a) - np.nanmin(a)) / 2
    return f"{np.nanmean(a):{fmt}} ± {spread:{fmt.lstrip('+')}}"


def row(label: str, run: Path) -> str:
    """One Markdown row: label, seeds, mean v, mean |v|, dist, displacement, coverage."""
    mv, mav, dist, disp, cover = [], [], [], [], []
    for d in _robots(run):
        m = json.loads((d / "metrics.json").read_text())
        ts = np.load(d / "timeseries.npz")
        mv.append(m["mean_v"])
        mav.append(m["mean_abs_v"])
        dist.append(m["dist"] if m.get("dist") is not None else np.nan)
        xy = ts["com_xy"]
        disp.append(float(np.linalg.norm(xy[-1] - xy[0])))
        cover.append(m["area_coverage"] if m.get("area_coverage") is not None else np.nan)
    seeds = ", ".join(f"{x:+.3f}" for x in mv)
    return (f"| {label} | {len(mv)} | {_stat(mv, '+.3f')} ({seeds}) | {_stat(mav, '.3f')} | "
            f"{_stat(dist, '+.2f')} | {_stat(disp, '.2f')} | {_stat(cover, '.2f')} |")


def rho(run_k1: Path, run_k0: Path) -> float | None:
    """ρ(v, k) over two guided runs that differ only in the map's direction: the time series of
    every seed of ``run_k1`` (k = 1: π(i) = i + 1) and of ``run_k0`` (k = 0: π(i) = i − 1) joined,
    the Pearson correlation of v with k (sims.metrics.rho_vk; +1: the map sets the direction)."""
    from sims import metrics as M

    vs, ks = [], []
    for run, k in ((run_k1, 1), (run_k0, 0)):
        for d in _robots(run):
            v = np.load(d / "timeseries.npz")["v"]
            vs.append(v)
            ks.append(np.full(len(v), k))
    return M.rho_vk(np.concatenate(vs), np.concatenate(ks))


def plot(out: Path, runs: list[tuple[str, Path]]) -> None:
    """The centre of mass's path of every robot of every run, one panel per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(3.2 * len(runs), 3.0), squeeze=False)
    for ax, (label, run) in zip(axes[0], runs, strict=True):
        for d in _robots(run):
            xy = np.load(d / "timeseries.npz")["com_xy"]
            ax.plot(xy[:, 0], xy[:, 1], lw=1.0)
            ax.plot(xy[-1, 0], xy[-1, 1], "k.", ms=4)
        ax.plot(0, 0, "k+", ms=8)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_aspect("equal", adjustable="datalim")
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("y (m)", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)


def gif(out: Path, seconds: float, overrides: list[str]) -> None:
    """Run the configured robot ``seconds`` s and write a GIF of robot 0's last 6 s (4 frames/s)."""
    import imageio.v2 as imageio
    import torch
    from hydra import compose, initialize_config_dir

    from sims.runner.assemble import build
    from sims.runner.cli import config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base="1.3"):
        cfg = compose(config_name="config", overrides=list(overrides))
    torch.set_num_threads(1)
    robot: Any
    robot, agent, _ = build(cfg)
    x = robot.reset(seed=int(cfg.seed))
    steps = int(round(seconds / robot.control_dt))
    frames = []
    for t in range(steps):
        x = robot.step(agent.step(x))
        if t >= steps - 600 and t % 25 == 0:
            frames.append(robot.render(0, width=200, height=150, pitch=-15.0))
    robot.close()
    imageio.mimsave(out, frames, duration=0.25, loop=0)


def main(argv: list[str]) -> None:
    if argv[:1] == ["--gif"]:
        gif(Path(argv[1]), float(argv[2]), argv[3:])
        return
    if argv[:1] == ["--rho"]:
        print(rho(Path(argv[1]), Path(argv[2])))
        return
    out = None
    if argv[:1] == ["--plot"]:
        out, argv = Path(argv[1]), argv[2:]
    runs = [(a.rsplit("=", 1)[0], Path(a.rsplit("=", 1)[1])) for a in argv]
    if out is not None:
        plot(out, runs)
        return
    print("| run | seeds | mean v (m/s) | mean abs v (m/s) | dist (m) | displacement (m) | coverage (%) |")
    print("|---|---|---|---|---|---|---|")
    for label, run in runs:
        print(row(label, run))


if __name__ == "__main__":
    main(sys.argv[1:])
