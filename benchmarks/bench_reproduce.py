"""``python -m benchmarks.bench_reproduce`` (the last part of ``make bench``): the reproduction
command's estimate, measured here, and the goal of issue 28 (the whole paper at its size in
≤ 2 h wall through the one command) met or not.

It is ``gso-reproduce --estimate --recalibrate``: a short calibration run of each kind of run
of the plan (robot, size, engine, step, batch; ``--calibration-seconds`` simulated seconds each,
on ``--jobs`` workers) and a rolling one per engine (guided, ``--rolling-seconds``, timed past the
onset), then the predicted wall time per figure and in total, at the load the calibration saw
and on cores free of other work (sims/reproduce/calibrate.py). The factors are cached in
``--out`` (default outputs/reproduce, where ``make reproduce`` reads them). It prints each
figure's engine and predicted wall time, the total against the goal, and where the time goes:
the worker-hours of each figure and of each kind of run, largest first, with their share.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from sims.reproduce import calibrate as cal
from sims.reproduce import cli
from sims.reproduce.plan import FIGURE_ENGINES, build_plan, parse_figures

#: The goal of issue 28: the whole paper through the one command, in hours of wall time.
GOAL_HOURS = 2.0


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="outputs/reproduce")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--figures", default=None)
    p.add_argument("--calibration-seconds", type=float, default=5.0)
    p.add_argument("--rolling-seconds", type=float, default=70.0)
    p.add_argument("--cached", action="store_true", help="reuse the cached calibration if any")
    args = p.parse_args(argv)
    tasks = build_plan(parse_figures(args.figures))
    print(f"\n# the reproduction command's estimate (gso-reproduce --estimate, {args.jobs} workers, "
          f"{os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f})")
    factors = cli._calibrate(tasks, Path(args.out), args.jobs, args.calibration_seconds,
                             recalibrate=not args.cached, rolling_seconds=args.rolling_seconds)
    est = cal.estimate(tasks, factors, args.jobs)
    print(cal.format_estimate(est, factors))
    print("  each figure alone (predicted wall on free cores / at this load; its engine):")
    for name, f in est["figures"].items():
        eng = " ".join(FIGURE_ENGINES[name].overrides) or "PyBullet (default)"
        print(f"    {name:6s} {f['wall_seconds_free'] / 60:6.1f} / {f['wall_seconds'] / 60:6.1f} min  "
              f"{eng}")
    wall, free = est["total"]["wall_seconds"] / 3600, est["total"]["wall_seconds_free"] / 3600
    ok = free <= GOAL_HOURS
    print(f"  [{'met' if ok else 'NOT met':7s}] the whole paper through gso-reproduce: predicted "
          f"{free:.2f} h wall on free cores ({wall:.2f} h at this load; goal <= {GOAL_HOURS:g} h; "
          "measured end to end: docs/reproduction/README.md, 'One command')")
    total = est["total"]["worker_seconds"] or 1.0
    print("    where the time goes (worker-hours at this load, share; longest run):")
    for name, f in sorted(est["figures"].items(), key=lambda kv: -kv[1]["worker_seconds"]):
        print(f"      {name:6s} {f['worker_seconds'] / 3600:6.2f} worker-h {f['worker_seconds'] / total:4.0%}"
              f"  {f['longest_seconds'] / 60:5.1f} min")
    by_kind: dict[str, float] = {}
    for t in tasks:
        by_kind[t.cost_class] = by_kind.get(t.cost_class, 0.0) + cal.predict(t, factors)
    print("    by kind of run:")
    for kind, w in sorted(by_kind.items(), key=lambda kv: -kv[1]):
        print(f"      {kind:40s} {w / 3600:6.2f} worker-h {w / total:4.0%}")


if __name__ == "__main__":
    main()
