"""Figures and tables of docs/demonstration.md and docs/adaptive_gamma.md from their runs.

    python docs/demonstration/make_figures.py RUNS_DIR

RUNS_DIR holds run directories named demo_d<±1>_s<seed>, poor_*, adapt_* (the commands are in
the docs). Writes docs/demonstration/demonstration.png, docs/demonstration/adaptive_gamma.png
(only where RUNS_DIR holds adaptive runs) and prints the tables.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent


def sliding(v: np.ndarray, n: int) -> np.ndarray:
    c = np.cumsum(np.insert(v, 0, 0.0))
    out = np.full(len(v), np.nan)
    out[n - 1:] = (c[n:] - c[:-n]) / n
    return out


def gamma_trace(run: Path) -> tuple[np.ndarray, np.ndarray]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run / "tb"), size_guidance={"scalars": 0})
    acc.Reload()
    ev = acc.Scalars("guidance/gamma")
    return np.array([e.step * 0.01 for e in ev]), np.array([e.value for e in ev])


def demonstration(runs: Path) -> None:
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    print("| run | demo <v> m/s | shift s | k of π | guided mean_v m/s | 2nd half m/s |")
    print("|---|---|---|---|---|---|")
    for run in [p for p in sorted(runs.glob("demo_d*_s*")) + sorted(runs.glob("poor_*")) if p.is_dir()]:
        mfile = run / "metrics.json"
        if not mfile.exists():
            z = run / "demonstration.npz"
            log = runs / f"{run.name}.log"
            lines = log.read_text().splitlines() if log.exists() else []
            err = [ln for ln in lines if ln.startswith("gso-run: demonstration:")][:1] if z.exists() else []
            print(f"| {run.name} | — | — | — | no guided phase: {' '.join(err)[:160]} | — |")
            continue
        m = json.loads(mfile.read_text())
        d = m["demonstration"]
        ts = np.load(run / "timeseries.npz")
        v = ts["v"]
        half = float(v[len(v) // 2:].mean())
        print(f"| {run.name} | {d['mean_v']:+.2f} | {d['shift']} | {d['k_equivalent']} | "
              f"{m['mean_v_guided']:+.3f} | {half:+.3f} |")
        if run.name.startswith("demo_"):
            fwd = "_d1_" in run.name
            col = "tab:blue" if fwd else "tab:red"
            ax[0].plot(ts["t"], sliding(v, 1000), color=col, lw=0.8)
            dz = np.load(run / "demonstration.npz")
            from gso_torch.demonstration import derive_coupling

            c = derive_coupling(dz["x"][:, 0], int(d["lag_steps"]))
            if c.shift_scores is not None:  # the circulant estimator scores every shift
                ax[1].plot(np.arange(1, len(c.shift_scores)), c.shift_scores[1:], "o-", color=col,
                           ms=3, lw=0.6)
            if run.name == "demo_d1_s1":
                im = ax[2].imshow(c.corr, cmap="RdBu_r", vmin=-1, vmax=1)
                ax[2].plot(c.perm, range(len(c.perm)), "kx", ms=6)
                fig.colorbar(im, ax=ax[2])
    ax[0].axhline(0, color="k", lw=0.5)
    ax[0].set(xlabel="t in the guided phase (s)", ylabel="v, 10 s mean (m/s)",
              title="guided phase (blue: demonstrated forward, red: backward)")
    m = 13
    for s, name, ha in ((m // 2 + 1, "k = 1", "left"), (m // 2, "k = 0", "right")):
        ax[1].axvline(s, color="0.6", ls="--", lw=0.8)
        ax[1].text(s, ax[1].get_ylim()[1] * 0.95, f" {name} ", ha=ha, fontsize=8)
    ax[1].set(xlabel="shift s of π(i) = (i + s) mod 13", ylabel="mean_i corr(x_i(t), x_{i+s}(t-1))",
              title="demonstrations: the circulant estimator's scores")
    ax[2].set(xlabel="j (source, t - 1)", ylabel="i (t)", title="corr, forward demo seed 1; x: chosen π")
    fig.tight_layout()
    fig.savefig(HERE / "demonstration.png", dpi=110)


def adaptive(runs: Path) -> None:
    names = ("adapt*", "fixed_*", "switch_*")
    found = [p for pat in names for p in sorted(runs.glob(pat)) if p.is_dir()]
    if not found:  # RUNS_DIR holds only the demonstration runs: leave adaptive_gamma.png as it is
        return
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    print("\n| run | s | mean_v m/s | 2nd half m/s | ρ(v, k) | γ mean | γ final | slow minutes |")
    print("|---|---|---|---|---|---|---|---|")
    for run in found:
        if not (run / "metrics.json").exists():
            continue
        m = json.loads((run / "metrics.json").read_text())
        ts = np.load(run / "timeseries.npz")
        v = ts["v"]
        minutes = v[: len(v) // 6000 * 6000].reshape(-1, 6000).mean(1)
        frozen = int((minutes[1:] < 0.3).sum())
        if "k" in ts.files:  # speed in the guided direction D = 2k - 1
            vd = v * (2.0 * ts["k"] - 1.0)
            minutes = vd[: len(vd) // 6000 * 6000].reshape(-1, 6000).mean(1)
            frozen = int((minutes[1:] < 0.3).sum())
        rho = "—" if m.get("rho_vk") is None else f"{m['rho_vk']:.3f}"
        gm = f"{m['gamma_mean']:.4f} | {m['gamma_final']:.4f}" if "gamma_mean" in m else f"{m['gamma']} (fixed) | —"
        print(f"| {run.name} | {m['sim_seconds']:.0f} | {m['mean_v']:+.3f} | {float(v[len(v) // 2:].mean()):+.3f} | "
              f"{rho} | {gm} | {frozen} of {len(minutes) - 1} |")
        if run.name.startswith("switch"):
            continue
        t, g = gamma_trace(run)
        ax[0].semilogy(t, g, lw=0.8, label=run.name)
        ax[1].plot(ts["t"], sliding(v, 1000), lw=0.8, label=run.name)
    ax[0].axhline(0.005, color="0.5", ls="--", lw=0.8)
    ax[0].set(xlabel="t (s)", ylabel="γ", title="adaptive γ(t) (dashed: best fixed γ of Fig. 4a)")
    ax[1].axhline(1.146, color="0.5", ls="--", lw=0.8)
    ax[1].axhline(0.8 * 1.146, color="0.5", ls=":", lw=0.8)
    ax[1].set(xlabel="t (s)", ylabel="v, 10 s mean (m/s)",
              title="speed (dashed: best fixed γ 10-min mean; dotted: 0.8 x)")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "adaptive_gamma.png", dpi=110)


if __name__ == "__main__":
    runs = Path(sys.argv[1])
    demonstration(runs)
    adaptive(runs)
