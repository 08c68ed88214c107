"""Tables and figures of docs/neural.md: `python docs/neural/plot_runs.py RUNS_DIR OUT_DIR`.

RUNS_DIR holds the gso-run directories named as in docs/neural.md (arm_deep_k1, ...).
"""
import json
import sys
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator  # type: ignore[import-untyped]

R = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("runs")
OUT = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(".")
OUT.mkdir(parents=True, exist_ok=True)

def robots(name):
    d = R / name
    if not (d / "b0" / "metrics.json").exists():
        return []
    out = []
    for b in sorted(d.glob("b*")):
        m = json.loads((b / "metrics.json").read_text())
        ts = np.load(b / "timeseries.npz")
        acc = EventAccumulator(str(b / "tb"), size_guidance={"scalars": 0})
        acc.Reload()
        tle = np.array([(e.step, e.value) for e in acc.Scalars("learning/tle")])
        out.append(dict(m=m, v=ts["v"], tle=tle))
    return out

def windows(v, dt=0.01, w=30.0):
    k = int(w / dt)
    return [float(v[i:i + k].mean()) for i in range(0, len(v) - k + 1, k)]

rows = []
for name in ["arm_deep_k1", "arm_sox_k1", "arm_deep_k0", "arm_sox_k0", "arm_deep_free", "arm_sox_free",
             "arm_deep_free12", "arm_sox_free12", "tw_deep_free", "tw_sox_free", "tw_deep_free300",
             "tw_sox_free300"]:
    rs = robots(name)
    for r in rs:
        m = r["m"]
        tle = r["tle"]
        half = len(tle) // 2
        rows.append((name, m["seed"], m["status"], m["mean_v"], m["mean_abs_v"],
                     " ".join(f"{x:+.2f}" for x in windows(r["v"])),
                     float(np.median(tle[:half, 1])) if len(tle) else float("nan"),
                     float(np.median(tle[half:, 1])) if len(tle) else float("nan"),
                     m.get("tts"), m.get("realtime_factor")))
with open(OUT / "summary.md", "w") as f:
    f.write("| run | seed | status | ⟨v⟩ m/s | ⟨\\|v\\|⟩ m/s | ⟨v⟩ per 30 s | TLE median 1st half | 2nd half | tts s | sim-s/wall-s |\n|---|---|---|---|---|---|---|---|---|---|\n")
    for r in rows:
        f.write(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:+.3f} | {r[4]:.3f} | {r[5]} | {r[6]:.3g} | {r[7]:.3g} | {r[8]} | {r[9]:.2f} |\n")
print((OUT / "summary.md").read_text())

def smooth(v, k=500):
    c = np.convolve(np.abs(v), np.ones(k) / k, mode="valid")
    return c

def median_blocks(tle, k=50):
    n = len(tle) // k
    t = tle[: n * k, 0].reshape(n, k).mean(1)
    return t, np.median(tle[: n * k, 1].reshape(n, k), axis=1)


for robot, pairs in (("armband", [("arm_deep_free12", "arm_sox_free12"), ("arm_deep_k1", "arm_sox_k1"), ("arm_deep_k0", "arm_sox_k0")]),
                     ("twowheeled", [("tw_deep_free300", "tw_sox_free300")])):
    have = [(a, b) for a, b in pairs if robots(a) or robots(b)]
    if not have:
        continue
    fig, axes = plt.subplots(2, len(have), figsize=(4.2 * len(have), 5.2), squeeze=False)
    for j, (a, b) in enumerate(have):
        for name, col in ((a, "C3"), (b, "C0")):
            for i, r in enumerate(robots(name)):
                lab = ("deep" if "deep" in name else "linear") if i == 0 else None
                v = r["v"] if "free" in name else r["v"]
                if "free" in name:
                    s = smooth(v)
                    axes[0, j].plot(np.arange(len(s)) * 0.01, s, col, lw=0.8, label=lab)
                    axes[0, j].set_ylabel("|v| (5-s mean), m/s")
                else:
                    s = np.convolve(v, np.ones(500) / 500, mode="valid")
                    axes[0, j].plot(np.arange(len(s)) * 0.01, s, col, lw=0.8, label=lab)
                    axes[0, j].set_ylabel("v (5-s mean), m/s")
                tle = r["tle"]
                if len(tle):
                    tt, tm = median_blocks(tle)
                    axes[1, j].semilogy(tt * 0.01, tm, col, lw=0.8, label=lab)
        axes[0, j].set_title(a.replace("_deep", "").replace("arm_", "ARMBAND ").replace("tw_", "TWOWHEELED ")
                             .replace("free300", "γ = 0").replace("free12", "γ = 0, c_init 1.2").replace("free", "γ = 0").replace("k1", "k = 1, γ = 0.003").replace("k0", "k = 0, γ = 0.003"), fontsize=9)
        axes[1, j].set_ylabel("TLE (5-s median)")
        axes[1, j].set_xlabel("t, s")
        axes[0, j].legend(fontsize=7)
        axes[0, j].axhline(0, color="k", lw=0.5)
    fig.tight_layout()
    fig.savefig(OUT / f"{robot}.png", dpi=80)
    print("wrote", OUT / f"{robot}.png")
