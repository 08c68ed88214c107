"""``gso-report``: the figures and tables of a sweep of ``gso-run`` (the command:
:mod:`sims.report.cli`).

- :mod:`sims.report.data`: reading runs, earlier reports and the reference numbers
  (``sims/data/reference.yaml``, its layout checked);
- :mod:`sims.report.stats`: the swept parameter, one row per swept value, derived measures;
- :mod:`sims.report.tables`: ``summary.csv`` and ``summary.md``;
- :mod:`sims.report.figures`: the sweep panels, the panels over time, the trajectories;
- :mod:`sims.report.cli`: :func:`report` (all of it for one sweep) and :func:`main`.

One run's picture, :func:`plot_run`, lives in :mod:`sims.plots` (the runner draws it too, and
neither imports the other); it is importable from here.
"""

from sims.plots import plot_run

from .cli import main, report
from .data import COLUMNS, DERIVED, REFERENCE_KINDS, Run, load_reference, load_runs, load_summary
from .figures import _errorbar
from .stats import SWEPT, summarize
from .tables import COLUMN_NOTES

__all__ = ["Run", "load_runs", "load_summary", "load_reference", "summarize", "report", "main",
           "plot_run", "SWEPT", "COLUMNS", "DERIVED", "COLUMN_NOTES", "REFERENCE_KINDS", "_errorbar"]
