"""Figures and tables of docs/demonstration.md and docs/adaptive_gamma.md from their runs.

    python docs/demonstration/make_figures.py RUNS_DIR

RUNS_DIR holds run directories named demo_d<±1>_s<seed> and poor_*, and the adaptive-γ runs
(fk_*, sw_*, any with guidance.adapt; the commands are in the docs). Writes docs/demonstration/demonstration.png, docs/demonstration/adaptive_gamma.png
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
    found = [p for p in sorted(runs.glob("demo_d*_s*")) + sorted(runs.glob("poor_*")) if p.is_dir()]
    if not found:  # RUNS_DIR holds only adaptive-γ runs: leave demonstration.png as it is
        return
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    print("| run | demo <v> m/s | shift s | k of π | guided mean_v m/s | 2nd half m/s |")
    print("|---|---|---|---|---|---|")
    for run in found:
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


def _robot_runs(runs: Path) -> list[Path]:
    """Every robot's run directory below ``runs`` (one per metrics.json: batched runs have b0, b1, …)."""
    return sorted(p.parent for p in runs.glob("**/metrics.json"))


def _protocol(run: Path) -> tuple[str, str]:
    """("fixed k" or "switching", "adaptive" or "γ = <value>") from the run's config.yaml."""
    import yaml

    cfg = yaml.safe_load((run / "config.yaml").read_text())
    g = cfg["guidance"]
    switching = cfg["teacher"].get("switch_every") is not None
    adapted = g.get("adapt") or json.loads((run / "metrics.json").read_text()).get("gamma_mean") is not None
    return ("switching" if switching else "fixed k", "adaptive" if adapted else f"γ = {g['gamma']:g}")


def adaptive(runs: Path) -> None:
    """The tables and docs/demonstration/adaptive_gamma.png of docs/adaptive_gamma.md.

    RUNS_DIR holds the runs of its "Reproduce" section (any names): fixed-k and switching runs,
    adaptive and fixed γ, told apart by their config.yaml. The best fixed γ is the one with the
    highest mean v over its seeds (fixed k) or the highest mean ρ(v, k) (switching).
    """
    found = [r for r in _robot_runs(runs) if (r / "config.yaml").exists()
             and "demonstration" not in json.loads((r / "metrics.json").read_text())]
    if not found:  # RUNS_DIR holds only the demonstration runs: leave adaptive_gamma.png as it is
        return
    groups: dict[tuple[str, str], list[Path]] = {}
    for r in found:
        groups.setdefault(_protocol(r), []).append(r)
    print("\n| protocol | γ | seed | s | mean v (m/s) | 2nd half (m/s) | ρ(v, k) | γ mean | γ final | slow minutes |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    means: dict[tuple[str, str], tuple[float, float]] = {}
    for key in sorted(groups):
        vs, rhos = [], []
        for r in groups[key]:
            m = json.loads((r / "metrics.json").read_text())
            ts = np.load(r / "timeseries.npz")
            v = ts["v"]
            vd = v * (2.0 * ts["k"] - 1.0) if "k" in ts.files else v
            minutes = vd[: len(vd) // 6000 * 6000].reshape(-1, 6000).mean(1)
            slow = int((minutes[1:] < 0.3).sum())
            rho = m.get("rho_vk")
            vs.append(m["mean_v"])
            if rho is not None:
                rhos.append(rho)
            gm = (f"{m['gamma_mean']:.4f} | {m['gamma_final']:.4f}" if m.get("gamma_mean") is not None
                  else "— | —")
            print(f"| {key[0]} | {key[1]} | {m['seed']} | {m['sim_seconds']:.0f} | {m['mean_v']:+.3f} | "
                  f"{float(v[len(v) // 2:].mean()):+.3f} | {'—' if rho is None else f'{rho:.3f}'} | {gm} | "
                  f"{slow} of {len(minutes) - 1} |")
        means[key] = (float(np.mean(vs)), float(np.mean(rhos)) if rhos else float("nan"))
    for proto, col in (("fixed k", 0), ("switching", 1)):
        fixed = {k: v[col] for k, v in means.items() if k[0] == proto and k[1] != "adaptive"}
        ad = means.get((proto, "adaptive"))
        if fixed and ad:
            best = max(fixed, key=lambda k: fixed[k])
            what = "mean v" if col == 0 else "ρ(v, k)"
            print(f"\n{proto}: adaptive {what} {ad[col]:.3f}; best fixed {best[1]} {fixed[best]:.3f}; "
                  f"ratio {ad[col] / fixed[best]:.2f}")
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    fixed_k = {k: v[0] for k, v in means.items() if k[0] == "fixed k" and k[1] != "adaptive"}
    for r in groups.get(("fixed k", "adaptive"), []) + groups.get(("switching", "adaptive"), []):
        proto = _protocol(r)[0]
        seed = json.loads((r / "metrics.json").read_text())["seed"]
        t, g = gamma_trace(r)
        ls = "-" if proto == "fixed k" else "--"
        ax[0].semilogy(t, g, ls=ls, lw=0.8, label=f"{proto}, seed {seed}")
        ts = np.load(r / "timeseries.npz")
        vd = ts["v"] * (2.0 * ts["k"] - 1.0) if "k" in ts.files else ts["v"]
        ax[1].plot(ts["t"], sliding(vd, 1000), ls=ls, lw=0.8, label=f"{proto}, seed {seed}")
    if fixed_k:
        best = max(fixed_k, key=lambda k: fixed_k[k])
        ax[1].axhline(fixed_k[best], color="0.4", ls="--", lw=0.8, label=f"best fixed ({best[1]}) mean")
        ax[1].axhline(0.8 * fixed_k[best], color="0.4", ls=":", lw=0.8, label="0.8 × that")
    ax[0].set(xlabel="t (s)", ylabel="γ", title="adaptive γ(t) (solid: fixed k; dashed: k switched)")
    ax[0].legend(fontsize=7)
    ax[1].set(xlabel="t (s)", ylabel="v·D, 10 s mean (m/s)", title="speed in the guided direction")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "adaptive_gamma.png", dpi=100)


if __name__ == "__main__":
    runs = Path(sys.argv[1])
    demonstration(runs)
    adaptive(runs)
