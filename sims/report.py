"""``gso-report SWEEP_DIR``: the paper's figure and a table from a multirun of ``gso-run``.

Reads every run below SWEEP_DIR (a ``metrics.json`` with the run's resolved ``config.yaml``
next to it and Hydra's ``.hydra/overrides.yaml`` in it or above it), detects the experiment
from ``experiment_name``, groups the runs by the swept parameter and writes into
``SWEEP_DIR/report/`` (or ``--out``):

- ``<fig>.png``: mean ± std over the runs, the paper's axes (fig2a, fig2b, fig4a, fig4b, fig5a,
  fig5b, fig6a, fig6b);
- ``summary.csv`` and ``summary.md``: one row per value of the swept parameter.

A sweep run in pieces is merged: several SWEEP_DIRs give the report of one sweep over all their
runs. A SWEEP_DIR may also be an earlier report (a directory holding ``summary.csv`` and
``summary.md``, e.g. a committed ``docs/reproduction/figN``): its rows join the rows of the runs,
so a figure whose first pieces' run directories are gone is completed from their summary. The
panels over time (Fig. 2b, 4b, 5b) need runs: one whose runs are all in summaries is not drawn
(a file of that name in the output directory is left as it is).

Where the authors' simulation (or the paper) gives a number for a panel, the figure draws it
beside ours (markers, ranges, guides), from the one data file ``sims/data/reference.yaml``
(:func:`load_reference`), which states each number's protocol, measure and source.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import metrics as M
from .plots import plot_run  # noqa: F401  (re-exported: its home is sims.plots)

__all__ = ["Run", "load_runs", "load_summary", "load_reference", "summarize", "report", "main"]

#: The swept parameter of each experiment (key in the resolved config) and its axis label.
SWEPT = {
    "fig2": ("guidance.gamma", "γ"),
    "fig4": ("guidance.gamma", "γ_S"),
    "fig5": ("guidance.gamma", "γ_S"),
    "fig6a": ("teacher.connections", "l (cross-motor connections)"),
    "fig6b": ("robot.segments", "m (segments)"),
}
COLUMNS = ("mean_v", "mean_abs_v", "mean_v_2nd_half", "against_k_pct", "rho_vk", "reversal_s",
           "missed_reversals", "dist", "tts", "area_coverage", "coverage_rel_pct",
           "mean_abs_omega_z")
#: columns derived from a run's time series (not in metrics.json)
DERIVED = ("mean_v_2nd_half", "against_k_pct", "reversal_s", "missed_reversals")
#: What each column of summary.md means (its footnote explains the columns it shows).
COLUMN_NOTES = {
    "mean_v": "⟨v⟩: mean signed velocity over the run (m/s)",
    "mean_abs_v": "⟨|v|⟩: mean speed (m/s)",
    "mean_v_2nd_half": "⟨v⟩ over the second half of the run (m/s)",
    "against_k_pct": "% of the run's non-overlapping 10-s windows in which the mean of v·D "
                     "(D = 2k − 1) is below −0.1 m/s, i.e. the robot moves against the guided "
                     "direction",
    "rho_vk": "ρ(v, k): correlation of v with D = 2k − 1 (needs a switching k)",
    "reversal_s": "reversal time (s): the run's median over its switches of k of the time from the "
                  f"switch to the first 10-s mean of v·D above {M.REVERSAL_SPEED:g} m/s in the new "
                  "phase; a switch not followed within its phase counts as the phase's length",
    "missed_reversals": "switches of k per run not followed by a reversal within their phase",
    "dist": "distance rolled, ∫v dt, in segment lengths",
    "tts": "time to start (s): the first t where the mean of v·D over [t, t + 10 s] exceeds "
           "0.2 m/s; (n) counts the runs that started",
    "area_coverage": "% of the 300 × 300 boxes of the arena visited",
    "coverage_rel_pct": "area coverage in % of the mean coverage at the smallest swept value",
    "mean_abs_omega_z": "⟨|ω_z|⟩: mean absolute yaw rate (rad/s)",
}


#: How each kind of reference entry is drawn (sims/data/reference.yaml explains the kinds).
REFERENCE_KINDS = ("points", "mean_std", "ranges", "vline", "guides", "after_switch")
_ENTRY_FIELDS = ("id", "figure", "source", "kind", "protocol", "measure", "data")
_PROTOCOL_FIELDS = ("robot", "m", "controller", "duration_s", "seeds")
#: kinds drawn in a time figure (matched by ``gamma``); the others in a sweep figure (``columns``)
_TIME_KINDS = ("guides", "after_switch")


@dataclass
class Run:
    """One run of a sweep."""

    path: Path
    config: dict[str, Any]
    metrics: dict[str, Any]
    overrides: list[str]

    def get(self, dotted: str) -> Any:
        node: Any = self.config
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return None
            node = node[part]
        return node

    def series(self) -> dict[str, np.ndarray]:
        with np.load(self.path / "timeseries.npz") as z:
            return {k: z[k] for k in z.files}


def _overrides(run_dir: Path, root: Path) -> list[str]:
    for d in (run_dir, *run_dir.parents):
        f = d / ".hydra" / "overrides.yaml"
        if f.exists():
            return list(yaml.safe_load(f.read_text()) or [])
        if d == root:
            break
    return []


def load_runs(sweep_dir: str | Path | Sequence[str | Path]) -> list[Run]:
    """All runs below ``sweep_dir`` (sorted by path), or below each of several sweep directories
    (the parts of one sweep run in pieces, e.g. split by sweep points): their runs are merged."""
    if not isinstance(sweep_dir, (str, Path)):
        return [r for d in sweep_dir for r in load_runs(d)]
    root = Path(sweep_dir)
    runs = []
    for mf in sorted(root.rglob("metrics.json")):
        d = mf.parent
        cf = d / "config.yaml"
        if not cf.exists():
            continue
        runs.append(Run(d, yaml.safe_load(cf.read_text()), json.loads(mf.read_text()),
                        _overrides(d, root)))
    return runs


def _is_report(d: str | Path) -> bool:
    return (Path(d) / "summary.csv").is_file()


def load_summary(report_dir: str | Path) -> tuple[str, list[dict[str, Any]]]:
    """The experiment and the rows of an earlier report (``summary.csv`` as :func:`report` wrote
    it; the experiment from the title of its ``summary.md``), typed as :func:`summarize` gives them.

    Raises:
        ValueError: If ``summary.md`` is missing or its title is not gso-report's.
    """
    d = Path(report_dir)
    md = d / "summary.md"
    title = md.read_text().split("\n", 1)[0] if md.is_file() else ""
    if not (title.startswith("# ") and ": " in title):
        raise ValueError(f"{md}: missing or not written by gso-report (its title '# <experiment>: "
                         f"<parameter>' names the experiment of {d / 'summary.csv'})")
    exp = title[2:].split(": ", 1)[0]
    rows = []
    with open(d / "summary.csv", newline="") as f:
        for raw in csv.DictReader(f):
            row: dict[str, Any] = {}
            for col, text in raw.items():
                if col == "param":
                    row[col] = text
                elif col in ("n", "completed") or col.endswith("_n"):
                    row[col] = int(text)
                else:
                    row[col] = float(text)
            for col in COLUMNS:  # a report written before a column existed has none of it
                if f"{col}_n" not in row:
                    row.update({f"{col}_mean": math.nan, f"{col}_std": math.nan, f"{col}_n": 0})
            rows.append(row)
    return exp, rows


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


def load_reference(path: str | Path | None = None) -> dict[str, Any]:
    """The numbers of the authors' simulation (and the paper) that the figures draw beside ours.

    Args:
        path: A YAML file of the layout of ``sims/data/reference.yaml``; ``None`` reads that file
            (shipped with the package).

    Returns:
        ``{"sources": {name: {"label", "text"}}, "entries": [...]}``; each entry as in the file
        (``id``, ``figure``, ``source``, ``kind``, ``protocol``, ``measure``, ``data``, and
        ``columns`` or ``gamma``), with ``label`` added: its source's label, then its ``legend``.

    Raises:
        ValueError: If a field is missing, or an entry names an unknown source or kind.
    """
    if path is None:
        text = resources.files(__package__).joinpath("data", "reference.yaml").read_text()
        name = "sims/data/reference.yaml"
    else:
        text, name = Path(path).read_text(), str(path)
    doc = yaml.safe_load(text) or {}
    sources = doc.get("sources")
    entries = doc.get("entries")
    if not isinstance(sources, dict) or not isinstance(entries, list):
        raise ValueError(f"{name}: needs 'sources' (a mapping) and 'entries' (a list)")
    for key, src in sources.items():
        if not isinstance(src, dict) or "label" not in src or "text" not in src:
            raise ValueError(f"{name}: source {key!r} needs 'label' and 'text'")
    out = []
    for i, e in enumerate(entries):
        missing = [f for f in _ENTRY_FIELDS if f not in e]
        missing += [f"protocol.{f}" for f in _PROTOCOL_FIELDS
                    if isinstance(e.get("protocol"), dict) and f not in e["protocol"]]
        if missing:
            raise ValueError(f"{name}: entry {e.get('id', i)!r} lacks {', '.join(missing)}")
        if e["source"] not in sources:
            raise ValueError(f"{name}: entry {e['id']!r}: source must be one of "
                             f"{sorted(sources)}, got {e['source']!r}")
        if e["kind"] not in REFERENCE_KINDS:
            raise ValueError(f"{name}: entry {e['id']!r}: kind must be one of "
                             f"{list(REFERENCE_KINDS)}, got {e['kind']!r}")
        where = "gamma" if e["kind"] in _TIME_KINDS else "columns"
        if where not in e:
            raise ValueError(f"{name}: entry {e['id']!r} of kind {e['kind']!r} lacks {where}")
        label = sources[e["source"]]["label"]
        out.append({**e, "label": f"{label}: {e['legend']}" if e.get("legend") else label})
    return {"sources": sources, "entries": out}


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


# ------------------------------------------------------------------------------ output


def _write_tables(rows: list[dict[str, Any]], out: Path, exp: str,
                  notes: list[str] | None = None) -> None:
    if not rows:
        return
    with open(out / "summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    shown = [c for c in COLUMNS if any(r[f"{c}_n"] for r in rows)]
    head = ["value", "n", *shown, "completed"]
    lines = [f"# {exp}: {rows[0]['param']}", "", "| " + " | ".join(head) + " |",
             "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['value']:g}", str(r["n"])]
        for c in shown:
            m, s, n = r[f"{c}_mean"], r[f"{c}_std"], r[f"{c}_n"]
            cells.append("—" if n == 0 else f"{m:.3g} ± {s:.2g}" + (f" ({n})" if n != r["n"] else ""))
        cells.append(str(r["completed"]))
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "value: the swept parameter; n: runs; completed: runs that ran to the end. Each "
              "measure is mean ± std over the runs, with (n) where it exists for fewer runs; "
              "— where it exists for none.", ""]
    lines += [f"- {c}: {COLUMN_NOTES[c]}" for c in shown]
    if notes:
        lines += ["", *[f"Note: {n}" for n in notes]]
    (out / "summary.md").write_text("\n".join(lines) + "\n")


def _errorbar(ax, rows, col: str, label: str, log_x: bool) -> None:
    x = np.array([r["value"] for r in rows])
    m = np.array([r[f"{col}_mean"] for r in rows])
    s = np.array([r[f"{col}_std"] for r in rows])
    ax.errorbar(x, m, yerr=s, marker="o", capsize=3, label=label)
    if log_x and np.any(x > 0):
        pos = x[x > 0]
        ax.set_xscale("symlog", linthresh=float(pos.min()))
        ax.set_xticks(x, [f"{v:g}" for v in x], rotation=45 if x.size > 4 else 0)
        ax.minorticks_off()
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)


def _draw_sweep_refs(ax: Any, entries: Sequence[Mapping[str, Any]], x_range: tuple[float, float],
                     sign: float = 1.0) -> int:
    """Draw the reference entries of a sweep panel whose x lies in ``x_range`` (the swept values'
    span; nothing is drawn outside it). ``points`` are drawn as v·D (D = 2k − 1 of the entry's k,
    v where k is null), times ``sign`` (the D of our runs); ``mean_std`` as it is (mean ± std
    of the reference's runs, like ours). Each artist's gid is the entry's id.
    Returns the number of artists drawn."""
    from matplotlib.transforms import offset_copy

    lo, hi = x_range
    inside = lambda x: lo <= float(x) <= hi  # noqa: E731
    drawn = 0
    for e in entries:
        data = e["data"]
        if e["kind"] == "points":
            pts = [(float(d["x"]), sign * _direction(d.get("k")) * float(v))
                   for d in data if inside(d["x"]) for v in d["values"]]
            if pts:
                xs, ys = zip(*pts, strict=True)
                ax.plot(xs, ys, ls="none", marker="D", ms=5, mfc="none", color="k", alpha=0.8,
                        label=e["label"], gid=e["id"])
                drawn += 1
        elif e["kind"] == "mean_std":
            rows = [(float(d["x"]), float(d["mean"]), float(d["std"])) for d in data if inside(d["x"])]
            if rows:
                xs, means, stds = zip(*rows, strict=True)
                beside = offset_copy(ax.transData, fig=ax.figure, x=5, units="points")  # not over ours
                bars = ax.errorbar(xs, means, yerr=stds, ls="none", marker="s", ms=6, mfc="none",
                                   color="k", capsize=3, alpha=0.8, label=e["label"], transform=beside)
                for artist in (bars.lines[0], *bars.lines[1], *bars.lines[2]):
                    artist.set_gid(e["id"])
                # drawn through an offset transform, which autoscaling ignores: the bars' data limits
                ax.update_datalim([(x, m + s) for x, m, s in rows] + [(x, m - s) for x, m, s in rows])
                ax.autoscale_view()
                drawn += 1
        elif e["kind"] == "ranges":
            bars = [(float(d["x"]), *map(float, d["range"])) for d in data if inside(d["x"])]
            if bars:
                xs, lows, highs = zip(*bars, strict=True)
                ax.vlines(xs, lows, highs, colors="k", lw=6, alpha=0.25, label=e["label"],
                          gid=e["id"])
                drawn += 1
        elif e["kind"] == "vline" and inside(data["x"]):
            ax.axvline(float(data["x"]), color="k", ls=":", lw=1.2, label=e["label"], gid=e["id"])
            drawn += 1
    return drawn


def _sweep_figure(rows, panels, xlabel: str, title: str, path: Path, log_x: bool,
                  refs: Sequence[Mapping[str, Any]] = (), sign: float = 1.0) -> Any:
    """The sweep's panels (mean ± std per swept value), each with the reference entries whose
    ``columns`` it shows. Returns the figure (already written to ``path``)."""
    from matplotlib.figure import Figure

    xs = [float(r["value"]) for r in rows if math.isfinite(float(r["value"]))]
    x_range = (min(xs), max(xs)) if xs else (math.inf, -math.inf)
    fig = Figure(figsize=(5 * len(panels), 3.6), layout="constrained")
    for i, group in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        for col, label in group:
            _errorbar(ax, rows, col, label, log_x)
        cols = {col for col, _ in group}
        drawn = _draw_sweep_refs(ax, [e for e in refs if cols & set(e.get("columns", ()))],
                                 x_range, sign)
        if len(group) > 1 or drawn:
            ax.legend(fontsize=7 if drawn else None)
            names = [label.rsplit(" (", 1) for _, label in group]
            units = {n[1] for n in names if len(n) == 2}
            if len(units) == 1 and all(len(n) == 2 for n in names):
                ax.set_ylabel(", ".join(n[0] for n in names) + f" ({units.pop()}")
            else:
                ax.set_ylabel(", ".join(label for _, label in group))
        ax.set_xlabel(xlabel)
    fig.suptitle(title)
    fig.savefig(path, dpi=120)
    return fig


def _nearest(values: Sequence[float], want: float) -> float:
    """The swept value closest to ``want`` on a log scale (0 only where no other is swept)."""
    vals = sorted(set(values))
    nonzero = [v for v in vals if v > 0] or vals
    return min(nonzero, key=lambda v: abs(math.log(v / want)) if v > 0 else math.inf)


def _time_panel(runs: list[Run], rows: list[dict[str, Any]], key: str, want: float,
                window_s: float, title: str, path: Path, with_d: bool,
                refs: Sequence[Mapping[str, Any]]) -> str:
    """The panel over time of the first 3 runs at the swept value nearest ``want`` (over every
    row, runs and earlier summaries alike). Returns a note, or "" where the panel is complete."""
    best = _nearest([float(r["value"]) for r in rows], want)
    chosen = [r for r in runs if _param_value(r, key) == best][:3]
    if not chosen:
        return (f"{path.name} not redrawn: {key}={best:g} has its runs only in an earlier summary "
                f"(a panel over time needs the runs; a {path.name} already here is kept)")
    return _time_figure(chosen, window_s, title, path, with_d, refs) or ""


def _draw_time_refs(ax: Any, entries: Sequence[Mapping[str, Any]], ts: Mapping[str, np.ndarray],
                    t_end: float, sign: float) -> int:
    """Draw the reference entries of a time figure within [0, ``t_end``]: ``guides`` at v·``sign``,
    ``after_switch`` after each switch of k in ``ts`` (one of the runs). Each artist's gid is the
    entry's id. Returns the number of artists drawn."""
    drawn = 0
    for e in entries:
        data = e["data"]
        if e["kind"] == "guides":
            segs = [(sign * float(g["v"]), float(g["from_s"]),
                     min(t_end, float(g["to_s"]) if g.get("to_s") is not None else t_end),
                     str(g.get("label", ""))) for g in data]
            segs = [sg for sg in segs if sg[1] < sg[2]]
            if segs:
                ys, a, b, _ = zip(*segs, strict=True)
                ax.hlines(ys, a, b, colors="k", linestyles="--", lw=1.2,
                          label=f"{e['label']}, read off its runs", gid=e["id"])
                for y, x0, _, text in segs:
                    ax.annotate(text, (x0, y), xytext=(2, 2), textcoords="offset points",
                                fontsize=7, va="bottom")
                drawn += 1
        elif e["kind"] == "after_switch" and "k" in ts and ts["k"].size > 1:
            k = np.asarray(ts["k"])
            dt = float(ts["dt"])
            idx = np.flatnonzero(np.diff(k) != 0) + 1
            t_sw = [float(i) * dt for i in idx]
            d_new = M.direction_signal(k[idx])
            lo, hi, then_v = float(data["from_s"]), float(data["to_s"]), data.get("then_v")
            spans = guides = 0
            for j, t0 in enumerate(t_sw):
                nxt = min(t_sw[j + 1] if j + 1 < len(t_sw) else t_end, t_end)
                if t0 + lo >= nxt:
                    continue
                ax.axvspan(t0 + lo, min(t0 + hi, nxt), color="0.5", alpha=0.25, lw=0,
                           label=(f"{e['label']}: reversal {lo:g}–{hi:g} s after a switch"
                                  if spans == 0 else "_nolegend_"), gid=e["id"])
                spans += 1
                if then_v is not None and t0 + hi < nxt:
                    ax.hlines(float(then_v) * float(d_new[j]), t0 + hi, nxt, colors="0.3",
                              linestyles="-.", lw=1.2,
                              label=(f"{e['label']}: then about {float(then_v):g} m/s the new way"
                                     if guides == 0 else "_nolegend_"), gid=e["id"])
                    guides += 1
            drawn += spans + guides
    return drawn


def _time_figure(runs: list[Run], window_s: float, title: str, path: Path, with_d: bool,
                 refs: Sequence[Mapping[str, Any]] = ()) -> str | None:
    """v's trailing mean over ``window_s`` (:func:`sims.metrics.trailing_mean`, drawn from the
    first full window on) for each run, and D = 2k − 1; the reference entries of ``refs`` whose
    ``gamma`` is the runs' γ_S, within the runs' duration.

    Returns:
        ``None``, or why the panel is empty (no run is as long as the window).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.6), layout="constrained")
    ax = fig.add_subplot()
    empty = None
    longest = 0.0
    curves = 0
    for r in runs:
        ts = r.series()
        dt = float(ts["dt"])
        w = max(1, int(round(window_s / dt)))
        longest = max(longest, ts["v"].size * dt)
        if ts["v"].size < w:
            continue
        tm = M.trailing_mean(ts["v"], w)[w - 1:]
        t = (np.arange(tm.size) + w) * dt
        stride = max(1, tm.size // 3000)
        ax.plot(t[::stride], tm[::stride], lw=0.8, label=f"seed {r.get('seed')}")
        curves += 1
    if with_d and runs and "k" in runs[0].series():
        ts = runs[0].series()
        ax.step(ts["t"][::10], M.direction_signal(ts["k"])[::10], "k--", lw=0.8, where="post",
                label="D = 2k − 1")
    if curves == 0:
        empty = (f"{path.name} has no curve: its {window_s:g}-s window is longer than the runs "
                 f"({longest:g} s simulated); run the sweep for longer than {window_s:g} s")
        ax.text(0.5, 0.5, "no curve:\n" + empty.split(": ", 1)[1], transform=ax.transAxes,
                ha="center", va="center", wrap=True)
    g = runs[0].get("guidance.gamma") if runs else None
    drawn = 0
    if runs and g is not None:
        mine = [e for e in refs if math.isclose(float(e["gamma"]), float(g), rel_tol=1e-9)]
        if mine:
            drawn = _draw_time_refs(ax, mine, runs[0].series(), longest,
                                    _run_direction(runs[0]))
    ax.set_title(f"{title} (γ_S = {g})")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"v, {M.trailing_label(window_s)} (m/s)")
    ax.axhline(0, color="gray", lw=0.5)
    if curves or with_d or drawn:
        ax.legend(fontsize=7)
    fig.savefig(path, dpi=120)
    return empty


def _draw_arena(ax: Any, run: Run) -> None:
    """The run's walls and obstacles (grey), as its robot config built them, in the robot's frame."""
    from matplotlib.patches import Rectangle
    from matplotlib.transforms import Affine2D

    from sims.robots.arena import arena_boxes, arena_spec

    if run.get("robot.arena") is None:
        return
    spec = arena_spec(str(run.get("robot.arena")), float(run.get("robot.arena_size") or 10.0),
                      int(run.get("robot.n_obstacles") or 0), int(run.get("robot.obstacle_seed") or 0))
    for (cx, cy), (hx, hy), yaw, _ in arena_boxes(spec, (0.0, 0.0)):
        rot = Affine2D().rotate_around(cx, cy, yaw) + ax.transData
        ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.6", lw=0, transform=rot))


def _trajectories(runs: list[Run], path: Path) -> None:
    from matplotlib.figure import Figure

    chosen = []
    for g in (0.0, 0.01, 0.1):
        rs = [r for r in runs if r.get("guidance.gamma") == g] or []
        if rs:
            chosen.append(min(rs, key=lambda r: r.get("seed") or 0))
    if not chosen:
        chosen = runs[:3]
    fig = Figure(figsize=(4 * len(chosen), 4), layout="constrained")
    for i, r in enumerate(chosen):
        ax = fig.add_subplot(1, len(chosen), i + 1)
        xy = r.series()["com_xy"]
        stride = max(1, xy.shape[0] // 20000)
        _draw_arena(ax, r)
        ax.plot(xy[::stride, 0], xy[::stride, 1], lw=0.5)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"γ = {r.get('guidance.gamma')}, seed {r.get('seed')}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    fig.suptitle("Fig. 2b: trajectories")
    fig.savefig(path, dpi=120)


def report(
    sweep_dir: str | Path | Sequence[str | Path], out: str | Path | None = None
) -> dict[str, Any]:
    """Write the figures and tables of the sweep in ``sweep_dir``.

    ``sweep_dir`` may be several directories that together hold one sweep (a figure run in
    pieces): the table and figures are those of one sweep over all their runs, written to ``out``
    (default: ``report/`` in the first directory). A directory holding ``summary.csv`` is an
    earlier report (:func:`load_summary`): its rows join those of the runs; panels over time are
    drawn from runs only (where the value they show has no runs here, the panel is not written
    and a note says so). Direction-dependent reference markers take k = 1 where no run says
    otherwise.

    Returns:
        ``{"experiment": ..., "param": ..., "rows": [...], "files": [...], "notes": [...]}``;
        ``notes`` says why a panel is empty or not drawn (also in summary.md).

    Raises:
        ValueError: If there are no runs and no earlier report, runs or reports of several
            experiments, or a swept value given twice.
    """
    dirs = [sweep_dir] if isinstance(sweep_dir, (str, Path)) else list(sweep_dir)
    if not dirs:
        raise ValueError("no sweep directory given")
    summaries = [(Path(d), *load_summary(d)) for d in dirs if _is_report(d)]
    sweeps = [d for d in dirs if not _is_report(d)]
    runs = load_runs(sweeps) if sweeps else []
    if not runs and not summaries:
        raise ValueError(f"no runs (metrics.json + config.yaml) found under {', '.join(map(str, dirs))}")
    names = {str(r.get("experiment_name")) for r in runs} | {e for _, e, _ in summaries}
    if len(names) != 1:
        raise ValueError(f"runs of several experiments under {', '.join(map(str, dirs))}: {sorted(names)}")
    exp = names.pop()
    if runs:
        key, xlabel = _swept_key(exp, runs)
    else:
        key = summaries[0][2][0]["param"] if summaries[0][2] else "guidance.gamma"
        xlabel = SWEPT.get(exp, (key, key))[1]
    parts = [(f"the runs under {', '.join(map(str, sweeps))}", summarize(runs, key))] if runs else []
    parts += [(str(d / "summary.csv"), rows) for d, _, rows in summaries]
    rows = _merge_rows(parts)
    out = Path(out) if out is not None else Path(dirs[0]) / "report"
    out.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    log_x = key == "guidance.gamma"
    entries = load_reference()["entries"]
    refs = lambda fig: [e for e in entries if e["figure"] == fig]  # noqa: E731
    signs = {_run_direction(r) for r in runs}
    sign = signs.pop() if len(signs) == 1 else 1.0
    if exp == "fig2":
        _sweep_figure(rows, [[("coverage_rel_pct", "area coverage (% of γ = 0)")],
                             [("mean_abs_omega_z", "⟨|ω_z|⟩ (rad/s)")]],
                      xlabel, "Fig. 2a: TWOWHEELED, pairwise teacher", out / "fig2a.png", log_x)
        if runs:
            _trajectories(runs, out / "fig2b.png")
        else:
            notes.append("fig2b.png not drawn: trajectories need runs, and every value is from "
                         "an earlier summary")
    elif exp == "fig4":
        _sweep_figure(rows, [[("mean_v", "⟨v⟩ (m/s)"), ("mean_abs_v", "⟨|v|⟩ (m/s)"),
                              ("mean_v_2nd_half", "⟨v⟩, 2nd half (m/s)")], [("tts", "tts (s)")]],
                      xlabel, "Fig. 4a: ARMBAND, k = 1", out / "fig4a.png", log_x,
                      refs("fig4a"), sign)
        notes.append(_time_panel(runs, rows, key, 0.003, 60.0, "Fig. 4b", out / "fig4b.png",
                                 with_d=False, refs=refs("fig4b")))
    elif exp == "fig5":
        _sweep_figure(rows, [[("mean_abs_v", "⟨|v|⟩ (m/s)")], [("rho_vk", "ρ(v, k)")]], xlabel,
                      "Fig. 5a: ARMBAND, k switched", out / "fig5a.png", log_x, refs("fig5a"))
        notes.append(_time_panel(runs, rows, key, 0.003, 10.0, "Fig. 5b", out / "fig5b.png",
                                 with_d=True, refs=refs("fig5b")))
    elif exp in ("fig6a", "fig6b"):
        _sweep_figure(rows, [[("dist", "dist (segment lengths)")], [("tts", "tts (s)")]], xlabel,
                      f"Fig. {exp[3:]}: ARMBAND, k = 1, γ = 0.003", out / f"{exp}.png", False,
                      refs(exp), sign)
    else:
        cols = [c for c in ("mean_v", "mean_abs_v") if any(r[f"{c}_n"] for r in rows)]
        _sweep_figure(rows, [[(c, f"{c} (m/s)") for c in cols]], xlabel, exp, out / f"{exp}.png",
                      log_x)
    notes = [n for n in notes if n]
    _write_tables(rows, out, exp, notes)
    files = sorted(str(p) for p in out.iterdir())
    return {"experiment": exp, "param": key, "rows": rows, "files": files, "notes": notes}


def main(argv: list[str] | None = None) -> None:
    """Console entry point ``gso-report``."""
    p = argparse.ArgumentParser(prog="gso-report", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep_dir", nargs="+",
                   help="a multirun directory of gso-run (e.g. multirun/fig4/<date>), or several "
                        "that together hold one sweep (their runs are merged); an earlier report "
                        "(a directory with summary.csv) adds its rows")
    p.add_argument("--out", default=None, help="output directory (default: the first SWEEP_DIR/report)")
    args = p.parse_args(argv)
    try:
        res = report(args.sweep_dir if len(args.sweep_dir) > 1 else args.sweep_dir[0], args.out)
    except (ValueError, OSError) as e:
        print(f"gso-report: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    print(f"{res['experiment']}: {len(res['rows'])} values of {res['param']}")
    for f in res["files"]:
        print(f"  {f}")
    for n in res["notes"]:
        print(f"gso-report: note: {n}")


if __name__ == "__main__":
    main()
