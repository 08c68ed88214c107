"""Fidelity measures of guided ARMBAND runs, for ours and for the LPZRobots reference alike.

Reads, per run, one of:

- a ``gso-run`` output directory or its ``timeseries.npz`` (``v`` at 100 Hz, ``y`` decimated);
- an ``.npz`` with ``v`` [T] or [T, B], ``y`` [T/10, (B,) m] and optionally ``com`` [T/10, (B,) 3]
  (centre of mass, for the height) and ``k`` [T] (a closed-loop driver's output);
- a reference run folder (LPZRobots ``guidingCMC/Armband_new`` with ``-f N '{+x[ +y[}'``): the
  controller log ``*.log`` with ``#C t x[0] … y[m-1]`` columns and the track file ``*_track_*.log``
  (``t x y z`` of the centre of mass every 0.5 s). Its speed is the finite difference of the track
  along −x (the reference rolls towards −x with k = 1; ours forward), so both read in the same
  sign: k = 1 is v > 0.

Prints per run: per-minute mean v, the per-minute mean of the spread of the motor values (std
across the m motors, then averaged over the minute: a travelling wave has it large, the
synchronised still state near 0), the per-minute mean centre-of-mass height, the 2nd-half mean v,
the number of frozen minutes after the start (minute mean of v·D < 0.3 m/s after the first
minute above it), the onset (first t with a 10-s mean of v·D > 0.2 m/s) and, with switching,
the time from each switch to the first 10-s mean of v·D > 0.3 m/s in the new direction,
the per-minute common mode of the motor values (their mean across motors) and the amplitude of
their spatial mode 2 (:func:`spatial_mode`: two waves around the ring, the fast mode's shape),
and the travelling wave of the 2nd half (:func:`wave`: frequency, wave number, distance per cycle)
(definitions of docs/reproduction/README.md and docs/fidelity.md). Run:
``python -m benchmarks.fidelity RUN [RUN ...] [--k 1] [--change-min 5]``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sims.metrics import reversal_times

__all__ = ["Trace", "load", "spatial_mode", "summarise", "wave", "main"]

DT = 0.01


@dataclass
class Trace:
    """One run resampled onto what the measures need.

    Attributes:
        name: Label.
        v: Rolling speed at ``dt_v`` s, ours sign (k = 1 forward), [T].
        dt_v: Sample interval of ``v``, s.
        spread: Std of the motor values across motors at ``dt_y`` s, [Ty].
        dt_y: Sample interval of ``spread``, s.
        com_z: Centre-of-mass height at ``dt_z`` s (empty if unknown).
        dt_z: Sample interval of ``com_z``, s.
        k: k at ``dt_v`` s (None: fixed k, given on the command line).
        y: The motor values at ``dt_y`` s, [Ty, m] (for the wave's frequency).
    """

    name: str
    v: np.ndarray
    dt_v: float
    spread: np.ndarray
    dt_y: float
    com_z: np.ndarray
    dt_z: float
    k: np.ndarray | None
    y: np.ndarray | None = None


def _reference(folder: Path, robot_col0: int = 1) -> Trace:
    logs = [p for p in folder.glob("*.log") if "_track_" not in p.name]
    tracks = sorted(folder.glob("*_track_*.log"))
    if not logs or not tracks:
        raise ValueError(f"run must hold a controller log and a track log, got {folder}")
    tr = np.loadtxt(tracks[0], comments="#")
    t_tr, x_tr, z_tr = tr[:, 0], tr[:, 1], tr[:, 3]
    dt_tr = float(np.median(np.diff(t_tr)))
    v = -np.gradient(x_tr, t_tr)  # reference: k = 1 rolls towards -x
    data = np.loadtxt(logs[0], comments="#")
    m = (data.shape[1] - robot_col0) // 2
    y = data[:, robot_col0 + m:robot_col0 + 2 * m]
    dt_y = float(np.median(np.diff(data[:, 0])))
    return Trace(folder.name, v, dt_tr, y.std(axis=1), dt_y, z_tr, dt_tr, None, y)


def load(path: str | Path, batch_index: int = 0) -> Trace:
    """Load one run (see the module docstring for the formats)."""
    p = Path(path)
    if p.is_dir() and (p / "timeseries.npz").exists():
        p = p / "timeseries.npz"
    if p.is_dir():
        return _reference(p)
    with np.load(p) as z:
        v = np.asarray(z["v"], dtype=np.float64)
        y = np.asarray(z["y"], dtype=np.float64)
        com = np.asarray(z["com"], dtype=np.float64) if "com" in z else None
        k = np.asarray(z["k"]) if "k" in z else None
    if v.ndim == 2:
        v = v[:, batch_index]
        y = y[:, batch_index]
        if com is not None:
            com = com[:, batch_index]
    every = max(1, int(round(len(v) / max(len(y), 1))))
    com_z = com[:, 2] if com is not None else np.zeros(0)
    if k is not None and (k.size != v.size or np.all(k == k.flat[0])):
        k = None
    name = f"{p.stem}[{batch_index}]"
    return Trace(name, v, DT, y.std(axis=1), DT * every, com_z, DT * every, k, y)


def _per_minute(a: np.ndarray, dt: float) -> np.ndarray:
    n = int(round(60.0 / dt))
    full = len(a) // n
    return a[: full * n].reshape(full, n).mean(axis=1) if full else np.zeros(0)


def _window_mean(a: np.ndarray, dt: float, window: float) -> np.ndarray:
    n = max(1, int(round(window / dt)))
    c = np.concatenate([[0.0], np.cumsum(a)])
    return (c[n:] - c[:-n]) / n  # mean over [i, i + n)


def spatial_mode(y: np.ndarray, n: int) -> np.ndarray:
    """The amplitude of spatial mode ``n`` of the motor values around the ring, per sample [T]:
    ``2 |Σ_i y_i e^{−2πi n i/m}| / m``, so that ``y_i = a cos(2π n i / m + φ)`` gives ``a``.
    The synchronised state (all motors at one value) has every mode n ≥ 1 at 0."""
    m = y.shape[1]
    return 2.0 * np.abs(np.fft.fft(y, axis=1)[:, n]) / m


def wave(tr: Trace, start_s: float | None = None, end_s: float | None = None,
         min_hz: float = 0.3) -> dict[str, float] | None:
    """The travelling wave of the motor values over ``[start_s, end_s)`` (default: the 2nd half).

    ``wave_hz``: the largest peak above ``min_hz`` of the motor values' power spectrum summed over
    the motors; ``wave_number``: the median phase step between neighbouring motors at that
    frequency × m / 2π (2: two waves around the ring; positive where motor i + 1 leads motor i);
    ``m_per_cycle``: the mean v over the window / ``wave_hz`` (the distance rolled per wave cycle).
    None without motor values or with fewer than 10 s of them.
    """
    if tr.y is None or tr.y.ndim != 2:
        return None
    t_end = len(tr.y) * tr.dt_y
    a = t_end / 2 if start_s is None else start_s
    b = t_end if end_s is None else min(end_s, t_end)
    y = tr.y[int(round(a / tr.dt_y)):int(round(b / tr.dt_y))]
    if len(y) * tr.dt_y < 10.0:
        return None
    y = y - y.mean(axis=0)
    freq = np.fft.rfftfreq(len(y), tr.dt_y)
    spec = np.fft.rfft(y, axis=0)
    power = (np.abs(spec) ** 2).sum(axis=1)
    power[freq < min_hz] = 0.0
    i = int(np.argmax(power))
    step = np.angle(spec[i, 1:] * np.conj(spec[i, :-1]))
    v = tr.v[int(round(a / tr.dt_v)):int(round(b / tr.dt_v))]
    hz = float(freq[i])
    return {"wave_hz": round(hz, 3),
            "wave_number": round(float(np.median(step)) * y.shape[1] / (2 * np.pi), 2),
            "m_per_cycle": round(float(v.mean()) / hz, 2) if hz > 0 else float("nan")}


def summarise(tr: Trace, k: int = 1, change_min: float = 0.0) -> dict[str, object]:
    """The measures of one run (see the module docstring)."""
    n = len(tr.v)
    t = np.arange(n) * tr.dt_v
    if tr.k is not None:
        kk = tr.k.astype(np.float64)
    elif change_min > 0:  # reference -change: k toggles every change_min minutes, starting at k
        phase = (t // (change_min * 60.0)).astype(int) % 2
        kk = np.where(phase == 0, k, 1 - k).astype(np.float64)
    else:
        kk = np.full(n, float(k))
    d = 2.0 * kk - 1.0
    vd = tr.v * d
    w10 = _window_mean(vd, tr.dt_v, 10.0)
    above = np.flatnonzero(w10 > 0.2)
    onset = float(above[0] * tr.dt_v) if above.size else None
    pm_vd = _per_minute(vd, tr.dt_v)
    started = np.flatnonzero(pm_vd > 0.3)
    frozen = int(np.sum(pm_vd[started[0] + 1:] < 0.3)) if started.size else None
    out: dict[str, object] = {
        "name": tr.name,
        "minutes": len(pm_vd),
        "v_per_min": np.round(_per_minute(tr.v, tr.dt_v), 2).tolist(),
        "spread_per_min": np.round(_per_minute(tr.spread, tr.dt_y), 3).tolist(),
        "com_z_per_min": np.round(_per_minute(tr.com_z, tr.dt_z), 2).tolist() if tr.com_z.size else [],
        "motor_mean_per_min": (np.round(_per_minute(tr.y.mean(axis=1), tr.dt_y), 2).tolist()
                               if tr.y is not None and tr.y.ndim == 2 else []),
        "mode2_per_min": (np.round(_per_minute(spatial_mode(tr.y, 2), tr.dt_y), 3).tolist()
                          if tr.y is not None and tr.y.ndim == 2 and tr.y.shape[1] > 4 else []),
        "v_2nd_half": round(float(tr.v[n // 2:].mean()), 3),
        "frozen_minutes": frozen,
        "onset_s": onset,
    }
    out.update(wave(tr) or {})
    reversals = reversal_times(tr.v, tr.dt_v, kk)
    if reversals:
        out["reversal_s"] = [None if r is None else round(r, 1) for _, r in reversals]
    return out


def main(argv: list[str] | None = None) -> None:
    """Print the measures of each run given on the command line."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="run dirs, timeseries.npz, driver .npz, reference folders")
    ap.add_argument("--k", type=int, default=1, help="fixed k (or the first k with --change-min)")
    ap.add_argument("--change-min", type=float, default=0.0, help="reference -change minutes")
    ap.add_argument("--batch", type=int, nargs="*", default=[0], help="batch indices of .npz runs")
    ap.add_argument("--wave-window", type=float, nargs=2, metavar=("START_S", "END_S"),
                    help="also measure the wave over this window of the run (s)")
    a = ap.parse_args(argv)
    for r in a.runs:
        idx = a.batch if Path(r).suffix == ".npz" and Path(r).name != "timeseries.npz" else [0]
        for b in idx:
            tr = load(r, b)
            s = summarise(tr, a.k, a.change_min)
            if a.wave_window:
                w = wave(tr, *a.wave_window) or {}
                s.update({f"{key}[{a.wave_window[0]:g},{a.wave_window[1]:g})": val for key, val in w.items()})
            print(" ".join(f"{key}={val}" for key, val in s.items()))


if __name__ == "__main__":
    main()
