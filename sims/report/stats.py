"""The statistics of a sweep: the swept parameter, one row per swept value (n, mean and std of
each measure), the measures derived from the runs' time series, and rows merged from several
sources."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np

from sims import metrics as M

from .data import COLUMNS, DERIVED, Run

__all__ = ["SWEPT", "summarize"]

#: The swept parameter of each experiment (key in the resolved config) and its axis label.
SWEPT = {
    "fig2": ("guidance.gamma", "γ"),
    "fig4": ("guidance.gamma", "γ_S"),
    "fig5": ("guidance.gamma", "γ_S"),
    "fig6a": ("teacher.connections", "l (cross-motor connections)"),
    "fig6b": ("robot.segments", "m (segments)"),
}


def _direction(k: Any) -> float:
    """D = 2k − 1 of a fixed k = 0 (−1); +1 for every other k and for none."""
    return -1.0 if k == 0 else 1.0


def _run_direction(run: Run) -> float:
    """The guided direction D of a run with a fixed k; +1 where k switches or is not taught."""
    return 1.0 if run.get("teacher.switch_every") else _direction(run.get("teacher.k"))


def _param_value(run: Run, key: str) -> float:
    value = run.get(key)
    if key == "teacher.connections" and value is None:  # null = all m
        value = run.get("robot.segments")
    return float(value) if value is not None else math.nan


def _swept_key(exp: str, runs: list[Run]) -> tuple[str, str]:
    if exp in SWEPT:
        return SWEPT[exp]
    varying = defaultdict(set)
    for r in runs:
        for o in r.overrides:
            k, _, v = o.partition("=")
            if k.lstrip("+~") != "seed":
                varying[k.lstrip("+~")].add(v)
    keys = [k for k, vs in varying.items() if len(vs) > 1]
    key = keys[0] if keys else "guidance.gamma"
    return key, key


def _stats(values: list[Any]) -> tuple[float, float, int]:
    x = np.array([v for v in values if isinstance(v, (int, float)) and v is not None], dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, 0
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else 0.0, int(x.size)


def _derived(run: Run) -> dict[str, float | None]:
    """Second-half mean speed, the % of 10-s windows moving against D = 2k − 1 and, where k
    switches, the reversal times (ARMBAND runs with a cross-motor teacher; None otherwise)."""
    if run.metrics.get("dist") is None or (run.path / "timeseries.npz").exists() is False:
        return {}
    ts = run.series()
    if ts["v"].size == 0:
        return {}
    out: dict[str, float | None] = {"mean_v_2nd_half": M.second_half_mean(ts["v"])}
    dt = float(ts["dt"])
    if "k" in ts and ts["v"].size * dt >= 10.0:  # at least one 10-s window
        out["against_k_pct"] = 100.0 * M.windows_against(ts["v"], dt, M.direction_signal(ts["k"]))
        reversals = M.reversal_times(ts["v"], dt, ts["k"])
        if reversals:
            out["reversal_s"] = float(np.median([phase if r is None else r for phase, r in reversals]))
            out["missed_reversals"] = float(sum(r is None for _, r in reversals))
    return out


def summarize(runs: list[Run], key: str) -> list[dict[str, Any]]:
    """One row per value of ``key``: n, mean and std of each measure, statuses.

    ``coverage_rel_pct`` is the area coverage in percent of the mean coverage at the smallest
    swept value (γ = 0 in Fig. 2a).
    """
    groups: dict[float, list[Run]] = defaultdict(list)
    for r in runs:
        groups[_param_value(r, key)].append(r)
    rows = []
    for value in sorted(groups):
        rs = groups[value]
        row: dict[str, Any] = {"param": key, "value": value, "n": len(rs)}
        for col in COLUMNS:
            if col == "coverage_rel_pct":
                vals = []  # below, from the rows' area coverage
            elif col in DERIVED:
                vals = [_derived(r).get(col) for r in rs]
            else:
                vals = [r.metrics.get(col) for r in rs]
            mean, std, n = _stats(vals)
            row[f"{col}_mean"], row[f"{col}_std"], row[f"{col}_n"] = mean, std, n
        row["completed"] = sum(r.metrics.get("status") == "completed" for r in rs)
        row["sim_seconds"] = _stats([r.metrics.get("sim_seconds") for r in rs])[0]
        rows.append(row)
    _relative_coverage(rows)
    return rows


def _merge_rows(parts: Sequence[tuple[str, list[dict[str, Any]]]]) -> list[dict[str, Any]]:
    """The rows of several sources (each ``(source, rows)``) as one table sorted by value, with the
    relative coverage taken against the smallest value's mean coverage over all of them.

    Raises:
        ValueError: If two sources hold the same value, or their rows sweep different parameters.
    """
    seen: dict[float, str] = {}
    params = {r["param"] for _, rows in parts for r in rows}
    if len(params) > 1:
        raise ValueError(f"the sources sweep different parameters: {sorted(params)}")
    merged = []
    for source, rows in parts:
        for r in rows:
            if r["value"] in seen:
                raise ValueError(f"{r['param']}={r['value']:g} is in both {seen[r['value']]} and "
                                 f"{source}: give each swept value once")
            seen[r["value"]] = source
            merged.append(dict(r))
    merged.sort(key=lambda r: r["value"])
    _relative_coverage(merged)
    return merged


def _relative_coverage(rows: list[dict[str, Any]]) -> None:
    """``coverage_rel_pct`` of each row (sorted by value), in place: its area coverage in % of the
    smallest value's mean coverage (the mean and std of each run's relative coverage)."""
    base = rows[0]["area_coverage_mean"] if rows else math.nan
    for r in rows:
        ok = r["area_coverage_n"] > 0 and base > 0
        r["coverage_rel_pct_mean"] = 100.0 * (r["area_coverage_mean"] / base) if ok else math.nan
        r["coverage_rel_pct_std"] = 100.0 * (r["area_coverage_std"] / base) if ok else math.nan
        r["coverage_rel_pct_n"] = r["area_coverage_n"] if ok else 0
