"""MuJoCo's physics settings against the fidelity targets of docs/fidelity.md section 5 (issue 28).

The grid is section 5's MuJoCo protocols (the same seeds, so each row reads beside that table's
``implicit`` numbers) run with one setting changed; by default ``robot.integrator=implicitfast``
at the default step (0.00125 s) and at 0.0025 s (the step of Figs. 6a and 6b). Two commands:

- ``python -m benchmarks.fidelity_settings commands [--root DIR] [--only NAME ...]`` prints the
  ``gso-run`` command of every run of the grid (each a batch of 3 seeds in one process, ``robot.threads=1 workers=1``), to
  run a few at a time (the outcomes do not depend on the load, only the wall time does);
- ``python -m benchmarks.fidelity_settings table [--root DIR]`` reads the finished runs under
  ``DIR/NAME`` with :mod:`benchmarks.fidelity` and prints one Markdown row per run: 2nd-half v per
  seed, onsets, frozen minutes after the start, the motor spread (its per-minute mean in
  minute 1 → in the last minute, range over the seeds) and, for switching runs, the reversal times
  and their median; plus the mean 2nd-half v·D (the two-directions target compares them).
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import dataclass
from pathlib import Path

from benchmarks.fidelity import load, summarise

__all__ = ["GRID", "Run", "commands", "row", "main"]

_ARMBAND = "robot=armband controller=semox teacher=cross_motor"
_FAST = "robot.integrator=implicitfast"
_DT25 = "robot.physics_dt=0.0025"


@dataclass(frozen=True)
class Run:
    """One run of the grid.

    Attributes:
        name: The run directory's name under the root.
        overrides: ``gso-run`` overrides (the engine, threads and run dir are added).
        k: The fixed k (the first k of a switching run).
        seeds: The batch's seeds (``seed=seeds[0] batch_size=len(seeds)``).
    """

    name: str
    overrides: str
    k: int
    seeds: tuple[int, ...]

    def command(self, root: Path) -> str:
        """The ``gso-run`` command line of this run."""
        return (f"gso-run {self.overrides} seed={self.seeds[0]} batch_size={len(self.seeds)} "
                f"robot.engine=mujoco robot.threads=1 workers=1 hydra.run.dir={root / self.name}")


def _fixed(gamma: float, k: int, seconds: int) -> str:
    return f"{_ARMBAND} teacher.k={k} guidance.gamma={gamma} duration={seconds}"


_SWITCH = "experiment=fig5 guidance.gamma=0.003 duration=1200"

#: Section 5's MuJoCo protocols with ``implicitfast``: at 0.00125 s (``if_``) and 0.0025 s (``if25_``).
GRID: tuple[Run, ...] = (
    Run("if_g01_k1", f"{_fixed(0.01, 1, 600)} {_FAST}", 1, (211, 212, 213)),
    Run("if_g01_k0", f"{_fixed(0.01, 0, 600)} {_FAST}", 0, (211, 212, 213)),
    Run("if_g003_k1", f"{_fixed(0.003, 1, 1200)} {_FAST}", 1, (401, 402, 403)),
    Run("if_fig5", f"{_SWITCH} {_FAST}", 0, (331, 332, 333)),
    Run("if_fig5_s334", f"{_SWITCH} {_FAST}", 0, (334, 335, 336)),
    Run("if_fig5_s337", f"{_SWITCH} {_FAST}", 0, (337, 338, 339)),
    Run("if_g01_k1_s51", f"{_fixed(0.01, 1, 600)} {_FAST}", 1, (51, 52, 53)),
    Run("if_g01_k0_s51", f"{_fixed(0.01, 0, 600)} {_FAST}", 0, (51, 52, 53)),
    Run("if25_g003_k1", f"{_fixed(0.003, 1, 1200)} {_FAST} {_DT25}", 1, (401, 402, 403)),
    Run("if25_fig6a_l8", f"experiment=fig6a teacher.connections=8 {_FAST} {_DT25}", 1, (101, 102, 103)),
    Run("if25_fig6a_l10", f"experiment=fig6a teacher.connections=10 {_FAST} {_DT25}", 1, (101, 102, 103)),
    Run("if25_fig6a_l13", f"experiment=fig6a teacher.connections=13 {_FAST} {_DT25}", 1, (101, 102, 103)),
    Run("if25_g01_k1", f"{_fixed(0.01, 1, 600)} {_FAST} {_DT25}", 1, (211, 212, 213)),
    Run("if25_g01_k0", f"{_fixed(0.01, 0, 600)} {_FAST} {_DT25}", 0, (211, 212, 213)),
    Run("if25_fig5", f"{_SWITCH} {_FAST} {_DT25}", 0, (331, 332, 333)),
)


def commands(root: Path, only: list[str] | None = None) -> list[str]:
    """The command lines of the grid's runs (those named in ``only``, if given)."""
    return [r.command(root) for r in GRID if not only or r.name in only]


def _fmt(xs: list[float], nd: int = 2) -> str:
    return ", ".join(f"{x:.{nd}f}" for x in xs)


def row(run: Run, root: Path) -> str | None:
    """One Markdown row of a finished run's measures (None if its run dir is not complete)."""
    d = root / run.name
    if not all((d / f"b{i}" / "timeseries.npz").exists() for i in range(len(run.seeds))):
        return None
    s = [summarise(load(d / f"b{i}"), run.k) for i in range(len(run.seeds))]
    v2 = [float(x["v_2nd_half"]) for x in s]  # type: ignore[arg-type]
    onset = ["—" if x["onset_s"] is None else f"{x['onset_s']:.0f}" for x in s]
    frozen = [str(x["frozen_minutes"]) for x in s]
    spreads = [x["spread_per_min"] for x in s]
    first = [sp[0] for sp in spreads]  # type: ignore[index]
    late = [sp[-1] for sp in spreads]  # type: ignore[index]
    cells = [run.name, f"{run.seeds[0]}–{run.seeds[-1]}", _fmt(v2), ", ".join(onset), ", ".join(frozen),
             f"{min(first):.2f} → {min(late):.2f}–{max(late):.2f}"]
    rev = [r for x in s for r in x.get("reversal_s", [])]  # type: ignore[attr-defined]
    if rev:
        done = [r for r in rev if r is not None]
        med = statistics.median(done) if done else float("nan")
        cells.append(f"{'; '.join(_fmt([r if r is not None else float('inf') for r in x.get('reversal_s', [])], 1) for x in s)}"  # type: ignore[attr-defined]
                     f" (median {med:.0f}, max {max(done) if done else float('nan'):.0f}, not reached {len(rev) - len(done)})")
    else:
        sign = 1.0 if run.k == 1 else -1.0
        cells.append(f"mean v·D {statistics.fmean(sign * v for v in v2):.2f}")
    return "| " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> None:
    """``commands`` or ``table`` (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("commands", "table"))
    ap.add_argument("--root", type=Path, default=Path("outputs/fidelity_settings"), help="the runs' parent dir")
    ap.add_argument("--only", nargs="*", help="run names (default: the whole grid)")
    a = ap.parse_args(argv)
    if a.what == "commands":
        print("\n".join(commands(a.root, a.only)))
        return
    print("| run | seeds | 2nd-half v (m/s) | onset (s) | frozen min | spread min 1 → last | reversals (s) / mean v·D |")
    print("|---|---|---|---|---|---|---|")
    for r in GRID:
        if a.only and r.name not in a.only:
            continue
        line = row(r, a.root)
        print(line if line is not None else f"| {r.name} | not finished | | | | | |")


if __name__ == "__main__":
    main()
