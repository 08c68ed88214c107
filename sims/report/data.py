"""The runs and reports ``gso-report`` reads, and the reference numbers it draws beside them.

A run is a directory with ``metrics.json`` and its resolved ``config.yaml`` (Hydra's
``.hydra/overrides.yaml`` in it or above it): :func:`load_runs`. An earlier report is a directory
with ``summary.csv`` and ``summary.md``: :func:`load_summary`. The reference numbers of the
authors' simulation and the paper are one data file, ``sims/data/reference.yaml``, whose layout
:func:`load_reference` checks.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["Run", "load_runs", "load_summary", "load_reference", "COLUMNS", "DERIVED",
           "REFERENCE_KINDS", "PAPER_PROTOCOL"]

#: The measures of a summary row (each as ``<col>_mean``, ``<col>_std``, ``<col>_n``).
COLUMNS = ("mean_v", "mean_abs_v", "mean_v_2nd_half", "against_k_pct", "rho_vk", "reversal_s",
           "missed_reversals", "dist", "tts", "area_coverage", "coverage_rel_pct",
           "mean_abs_omega_z")


#: columns derived from a run's time series (not in metrics.json)
DERIVED = ("mean_v_2nd_half", "against_k_pct", "reversal_s", "missed_reversals")


#: How each kind of reference entry is drawn (sims/data/reference.yaml explains the kinds).
REFERENCE_KINDS = ("points", "mean_std", "ranges", "vline", "guides", "after_switch")


#: The paper's runs per swept value and their duration (s), as its text gives them: Fig. 2 5 × 20 min,
#: Figs. 4 and 5 5 × 30 min, Figs. 6a and 6b 20 × 10 min.
PAPER_PROTOCOL = {"fig2": (5, 1200.0), "fig4": (5, 1800.0), "fig5": (5, 1800.0),
                  "fig6a": (20, 600.0), "fig6b": (20, 600.0)}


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
        text = resources.files("sims").joinpath("data", "reference.yaml").read_text()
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
