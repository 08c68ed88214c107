"""``summary.csv`` and ``summary.md``: the rows of a sweep as a table, with a footnote per
measure shown."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from sims import metrics as M

from .data import COLUMNS

__all__ = ["COLUMN_NOTES"]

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
