"""The paper's claims checked on a figure's summary rows: the verdict table of a reproduction.

Each figure's claims, as the paper states them (docs/reproduction/README.md quotes them under
"Paper:"), become a measure on the rows of ``gso-report``'s summary (means over the runs of each
swept value) and a criterion written beside it, so that a reader sees what "holds" means:

- a trend ("falls with γ") is Spearman's rank correlation of the measure with the swept value,
  ≤ −0.8 (or ≥ 0.8 for a rise) over the values where the measure exists;
- "about the same" is within a factor of 2 from the smallest to the largest;
- "full performance from about l = 8" is: the first l that reaches 85 % of the largest l's
  distance is at most 9 (the README's reading: 85 % of l = 13's).

:func:`verdicts` gives the rows, :func:`verdict_table` the markdown table. A claim whose measure
is missing (e.g. no run started, so no tts) is "n/a", never "holds".
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["verdicts", "verdict_table", "spearman"]

Row = dict[str, Any]


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (nan for fewer than 3 points; ties share
    their mean rank)."""
    if len(x) < 3:
        return math.nan

    def ranks(v: Sequence[float]) -> np.ndarray:
        a = np.asarray(v, dtype=float)
        order = a.argsort(kind="stable")
        r = np.empty(len(a))
        r[order] = np.arange(len(a), dtype=float)
        for u in np.unique(a):
            r[a == u] = r[a == u].mean()
        return r

    rx, ry = ranks(x), ranks(y)
    if rx.std() == 0 or ry.std() == 0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


def _col(rows: Sequence[Row], col: str) -> list[tuple[float, float]]:
    """(value, mean of ``col``) for each row where the mean exists, sorted by value."""
    out = []
    for r in rows:
        m = r.get(f"{col}_mean")
        if m is not None and isinstance(m, (int, float)) and math.isfinite(m):
            out.append((float(r["value"]), float(m)))
    return sorted(out)


def _at(pts: list[tuple[float, float]], value: float) -> float | None:
    return next((m for v, m in pts if v == value), None)


def _trend(rows: Sequence[Row], col: str, sign: int, where: Callable[[float], bool] = lambda v: True,
           what: str = "") -> tuple[str, bool | None]:
    pts = [(v, m) for v, m in _col(rows, col) if where(v)]
    rho = spearman([v for v, _ in pts], [m for _, m in pts])
    crit = f"Spearman ρ of {col}{what} with the value {'≥ 0.8' if sign > 0 else '≤ −0.8'}"
    if math.isnan(rho):
        return f"{crit}: too few values", None
    return f"{crit}: {rho:+.2f} over {len(pts)} values", bool(rho * sign >= 0.8 - 1e-9)  # ρ = 0.8 exactly at n = 4


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _fig2(rows: Sequence[Row]) -> list[tuple[str, str, bool | None]]:
    cov = [(v, m) for v, m in _col(rows, "coverage_rel_pct") if v > 0]
    out = [("⟨|ω_z|⟩ falls with rising γ", *_trend(rows, "mean_abs_omega_z", -1))]
    if not cov:
        return out + [("coverage rises with γ", "no coverage", None)]
    best_v, best = max(cov, key=lambda p: p[1])
    out.append(("coverage rises with γ", f"largest coverage of γ > 0 ≥ 110 % of γ = 0's: "
                f"{_fmt(best)} % at γ = {best_v:g}", best >= 110))
    last_v, last = cov[-1]
    out.append(("until guidance dominates and performance drops",
                f"coverage at the largest γ ({last_v:g}) < 90 % of the largest: {_fmt(last)} "
                f"against {_fmt(best)} %", last < 0.9 * best and best_v != last_v))
    first_v, first = cov[0]
    out.append(("already small γ has a large effect",
                f"coverage at the smallest γ > 0 ({first_v:g}) ≥ 110 %: {_fmt(first)} %",
                first >= 110))
    return out


def _fig4(rows: Sequence[Row]) -> list[tuple[str, str, bool | None]]:
    v = _col(rows, "mean_v")
    v0 = _at(v, 0.0)
    out = [("γ = 0 gives ⟨v⟩ ≈ 0", "no γ = 0 runs" if v0 is None else
            f"|⟨v⟩| at γ = 0 < 0.1 m/s: {_fmt(v0)}", None if v0 is None else abs(v0) < 0.1)]
    out.append(("⟨v⟩ rises distinctly with γ_S",
                *_trend(rows, "mean_v", +1, lambda g: g <= 0.01, " (γ_S ≤ 0.01)")))
    if v:
        best_g, best = max(v, key=lambda p: p[1])
        last_g, last = v[-1]
        out.append(("then falls for excessive γ_S",
                    f"⟨v⟩ at the largest γ_S ({last_g:g}) < 90 % of the largest ⟨v⟩: "
                    f"{_fmt(last)} against {_fmt(best)} m/s", last < 0.9 * best and best_g != last_g))
    out.append(("(reference) the start time falls with γ_S",
                *_trend(rows, "tts", -1, lambda g: g > 0, " (γ_S > 0)")))
    return out


def _fig5(rows: Sequence[Row]) -> list[tuple[str, str, bool | None]]:
    rho = _col(rows, "rho_vk")
    r0 = _at(rho, 0.0)
    out = [("γ = 0 gives ρ ≈ 0", "no γ = 0 runs" if r0 is None else
            f"|ρ(v, k)| at γ = 0 < 0.2: {_fmt(r0)}", None if r0 is None else abs(r0) < 0.2)]
    absv = dict(_col(rows, "mean_abs_v"))
    strong = [g for g, r in rho if g > 0 and r >= 0.5 and absv.get(g, 0.0) >= 0.5]
    out.append(("a range of γ_S gives high ⟨|v|⟩ and strong ρ",
                "at least 2 values of γ_S with ρ ≥ 0.5 and ⟨|v|⟩ ≥ 0.5 m/s: "
                + (", ".join(f"{g:g}" for g in strong) or "none"), len(strong) >= 2))
    return out


def _fig6a(rows: Sequence[Row]) -> list[tuple[str, str, bool | None]]:
    out = [("with rising l the robot starts earlier", *_trend(rows, "tts", -1))]
    dist = _col(rows, "dist")
    if not dist or dist[-1][1] <= 0:
        return out + [("full performance from about l = 8", "no distance at the largest l", None)]
    full = dist[-1][1]
    first = next(v for v, m in dist if m >= 0.85 * full)
    out.append(("full performance from about l = 8",
                f"the first l with ≥ 85 % of l = {dist[-1][0]:g}'s distance is ≤ 9: l = {first:g}",
                first <= 9))
    return out


def _fig6b(rows: Sequence[Row]) -> list[tuple[str, str, bool | None]]:
    tts = [(m, t) for m, t in _col(rows, "tts") if t > 0]
    out: list[tuple[str, str, bool | None]] = []
    if len(tts) >= 2:
        lo, hi = min(t for _, t in tts), max(t for _, t in tts)
        out.append(("tts about the same up to m = 40 (no scaling problem)",
                    f"largest tts ≤ 2 × the smallest: {_fmt(lo)} … {_fmt(hi)} s", hi <= 2 * lo))
    else:
        out.append(("tts about the same up to m = 40 (no scaling problem)", "too few tts", None))
    dist = _col(rows, "dist")
    if len(dist) >= 3:
        best_m, best = max(dist, key=lambda p: p[1])
        (m0, d0), (m1, d1) = dist[0], dist[-1]
        out.append(("small robots slower than medium ones",
                    f"distance at m = {m0:g} < 50 % of the largest ({_fmt(best)} at m = "
                    f"{best_m:g}): {_fmt(d0)}", d0 < 0.5 * best and best_m != m0))
        out.append(("large ones slower again",
                    f"distance at m = {m1:g} < 50 % of the largest: {_fmt(d1)}",
                    d1 < 0.5 * best and best_m != m1))
    return out


_CLAIMS: dict[str, Callable[[Sequence[Row]], list[tuple[str, str, bool | None]]]] = {
    "fig2": _fig2, "fig4": _fig4, "fig5": _fig5, "fig6a": _fig6a, "fig6b": _fig6b}


def verdicts(figure: str, rows: Sequence[Row]) -> list[tuple[str, str, bool | None]]:
    """(claim, measure and criterion with our number, holds: True / False / None = n/a) per
    claim of ``figure`` on its summary ``rows`` (``[]`` for a figure without claims here)."""
    fn = _CLAIMS.get(figure)
    return fn(rows) if fn is not None else []


def verdict_table(figure: str, rows: Sequence[Row]) -> str:
    """The markdown table of :func:`verdicts`."""
    lines = ["| the paper's claim | measure and criterion: ours | holds |", "|---|---|---|"]
    for claim, measure, ok in verdicts(figure, rows):
        lines.append(f"| {claim} | {measure} | {'n/a' if ok is None else 'yes' if ok else 'no'} |")
    return "\n".join(lines)
