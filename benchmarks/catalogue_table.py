"""The catalogue table of docs/robots.md ("The catalogue: snake and hexapod") from gso-run run dirs.

``python -m benchmarks.catalogue_table LABEL=RUN_DIR ...`` prints one Markdown row per guidance
factor of each run (its robots ``b0``, ``b1``, ... are the seeds, grouped by their γ): seeds, the
distance travelled (metrics.json ``dist``, m, signed along the robot's +x), mean v and mean |v|
(m/s), the largest |distance| of a seed, ρ(v, k) (n/a where k is fixed), and
the centre of mass's net displacement and path length per second (:func:`path_measures`);
``--track LABEL=LOG,LOG ...`` measures the authors' LPZRobots track files the same way;
``--plot OUT.png`` also draws every robot's centre-of-mass path (timeseries.npz ``com_xy``),
one panel per run, unguided grey and guided coloured.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def _robots(run: Path) -> list[Path]:
    subs = sorted(p for p in run.glob("b[0-9]*") if (p / "metrics.json").exists())
    return subs or [run]


def rows(label: str, run: Path) -> list[str]:
    """Markdown rows of one run dir, one per γ."""
    by_gamma: dict[float, list[dict]] = {}
    for r in _robots(run):
        m = json.loads((r / "metrics.json").read_text())
        by_gamma.setdefault(float(m["gamma"]), []).append(m)
    out = []
    for gamma, ms in sorted(by_gamma.items()):
        dist = np.array([m["dist"] for m in ms])
        v = np.array([m["mean_v"] for m in ms])
        av = np.array([m["mean_abs_v"] for m in ms])
        rho = [m["rho_vk"] for m in ms if m.get("rho_vk") is not None]
        seeds = ",".join(str(m["seed"]) for m in ms)
        net, speed = zip(*(path_measures(run, m) for m in ms), strict=True)
        out.append(
            f"| {label} | {gamma:g} | {seeds} | {ms[0]['sim_seconds']:.0f} | {dist.mean():+.2f} ± {dist.std():.2f} | "
            f"{v.mean():+.4f} | {av.mean():.4f} | {np.abs(dist).max():.2f} | "
            f"{'n/a' if not rho else f'{np.mean(rho):.2f}'} | "
            f"{np.mean(net):.2f} ± {np.std(net):.2f} | {np.mean(speed):.3f} |")
    return out


HEADER = ("| run | γ_S | seeds | s | distance, m (mean ± sd) | mean v, m/s | mean abs v, m/s | "
          "max abs distance, m | ρ(v,k) | net displacement, m | path speed, m/s |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|")


def path_measures(run: Path, m: dict) -> tuple[float, float]:
    """(net horizontal displacement of the centre of mass, m; its path length per second, m/s),
    the path sampled once a second: the measures the authors' track files (centre every 0.5-1 s)
    give too."""
    sub = run / f"b{m['batch_index']}" if (run / f"b{m['batch_index']}").exists() else run
    xy = np.load(sub / "timeseries.npz")["com_xy"]
    step = max(1, round(1.0 / float(m["control_dt"])))
    pts = xy[::step]
    net = float(np.hypot(*(xy[-1] - xy[0])))
    return net, float(np.hypot(*np.diff(pts, axis=0).T).sum() / float(m["sim_seconds"]))


def plot(out: Path, runs: list[tuple[str, Path]]) -> None:
    """Centre-of-mass paths, one panel per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(3.4 * len(runs), 3.2), squeeze=False)
    for ax, (label, run) in zip(axes[0], runs, strict=True):
        for r in _robots(run):
            m = json.loads((r / "metrics.json").read_text())
            xy = np.load(r / "timeseries.npz")["com_xy"]
            guided = float(m["gamma"]) > 0
            ax.plot(xy[:, 0] - xy[0, 0], xy[:, 1] - xy[0, 1], lw=1.2,
                    color="tab:red" if guided else "0.55",
                    label=f"γ={m['gamma']:g}, seed {m['seed']}")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("x, m")
        ax.set_ylabel("y, m")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out, dpi=90)


def track_row(label: str, logs: list[Path]) -> str:
    """One Markdown row of the authors' runs: their track files (``#C t x y z``, the robot's
    centre), one per seed, measured as :func:`path_measures` (net displacement, path per second)."""
    net, speed, secs = [], [], []
    for log in logs:
        a = np.loadtxt(log, comments="#")
        t, xy = a[:, 0], a[:, 1:3]
        step = max(1, round(1.0 / float(np.median(np.diff(t)))))
        pts = xy[::step]
        net.append(float(np.hypot(*(xy[-1] - xy[0]))))
        speed.append(float(np.hypot(*np.diff(pts, axis=0).T).sum() / (t[-1] - t[0])))
        secs.append(t[-1] - t[0])
    return (f"| {label} | {len(logs)} | {np.mean(secs):.0f} | {np.mean(net):.2f} ± {np.std(net):.2f} | "
            f"{np.mean(speed):.3f} |")


def main(argv: list[str]) -> None:
    if argv[:1] == ["--track"]:  # LABEL=LOG,LOG,... : the authors' track files
        print("| run | seeds | s | net displacement, m | path speed, m/s |\n|---|---|---|---|---|")
        for a in argv[1:]:
            label, files = a.split("=", 1)
            print(track_row(label, [Path(f) for f in files.split(",")]))
        return
    out = None
    if argv[:1] == ["--plot"]:
        out, argv = Path(argv[1]), argv[2:]
    runs = [(a.split("=", 1)[0], Path(a.split("=", 1)[1])) for a in argv]
    print(HEADER)
    for label, run in runs:
        print("\n".join(rows(label, run)))
    if out is not None:
        plot(out, runs)


if __name__ == "__main__":
    main(sys.argv[1:])
