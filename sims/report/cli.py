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
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .data import _is_report, load_reference, load_runs, load_summary
from .figures import _sweep_figure, _time_panel, _trajectories, protocol_line
from .stats import SWEPT, _merge_rows, _run_direction, _swept_key, summarize
from .tables import _write_tables

__all__ = ["report", "main"]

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
                      xlabel, "Fig. 2a: TWOWHEELED, pairwise teacher", out / "fig2a.png", log_x,
                      protocol=protocol_line("fig2a", runs, rows))
        if runs:
            _trajectories(runs, out / "fig2b.png")
        else:
            notes.append("fig2b.png not drawn: trajectories need runs, and every value is from "
                         "an earlier summary")
    elif exp == "fig4":
        _sweep_figure(rows, [[("mean_v", "⟨v⟩ (m/s)"), ("mean_abs_v", "⟨|v|⟩ (m/s)"),
                              ("mean_v_2nd_half", "⟨v⟩, 2nd half (m/s)")], [("tts", "tts (s)")]],
                      xlabel, "Fig. 4a: ARMBAND, k = 1", out / "fig4a.png", log_x,
                      refs("fig4a"), sign, protocol_line("fig4a", runs, rows, refs("fig4a")))
        notes.append(_time_panel(runs, rows, key, 0.003, 60.0, "Fig. 4b", out / "fig4b.png",
                                 with_d=False, refs=refs("fig4b")))
    elif exp == "fig5":
        _sweep_figure(rows, [[("mean_abs_v", "⟨|v|⟩ (m/s)")], [("rho_vk", "ρ(v, k)")]], xlabel,
                      "Fig. 5a: ARMBAND, k switched", out / "fig5a.png", log_x, refs("fig5a"),
                      protocol=protocol_line("fig5a", runs, rows, refs("fig5a")))
        notes.append(_time_panel(runs, rows, key, 0.003, 10.0, "Fig. 5b", out / "fig5b.png",
                                 with_d=True, refs=refs("fig5b")))
    elif exp in ("fig6a", "fig6b"):
        _sweep_figure(rows, [[("dist", "dist (segment lengths)")], [("tts", "tts (s)")]], xlabel,
                      f"Fig. {exp[3:]}: ARMBAND, k = 1, γ = 0.003", out / f"{exp}.png", False,
                      refs(exp), sign, protocol_line(exp, runs, rows, refs(exp)))
    else:
        cols = [c for c in ("mean_v", "mean_abs_v") if any(r[f"{c}_n"] for r in rows)]
        _sweep_figure(rows, [[(c, f"{c} (m/s)") for c in cols]], xlabel, exp, out / f"{exp}.png",
                      log_x, protocol=protocol_line(exp, runs, rows))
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
