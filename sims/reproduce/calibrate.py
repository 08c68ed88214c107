"""The measured cost of each kind of run on this machine, and the predicted wall time.

A task's cost (seconds of one worker) is ``factor × robot-seconds + overhead``, per cost class
(:attr:`sims.reproduce.plan.Task.cost_class`: robot kind, size, engine, physics step, batch
size). Both numbers are measured, never assumed: :func:`calibration_tasks` makes one short run
per class (``seconds`` simulated seconds, the class's batch size, its first task's config), run
on the same number of workers as the reproduction itself (so under the same contention for the
cores), and :func:`factors_from_runs` reads ``factor = wall_seconds / (B · sim_seconds)`` from
each run's ``metrics.json`` (the closed loop's own wall time) and ``overhead`` = the process's
wall time beyond it (start-up: imports, building the world; the end: plots). They are cached in
``<out>/calibration.json`` with the date, the machine's cores and load, and reused until
``--recalibrate``.

:func:`estimate` is the predicted wall time of each figure alone and of the whole plan on
``jobs`` workers: the schedule's makespan (:func:`sims.reproduce.schedule.makespan`) of the
predicted costs.
"""

from __future__ import annotations

import json
import os
import platform
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .plan import Task
from .schedule import Result, makespan

__all__ = ["CALIBRATION_FILE", "Factor", "calibration_tasks", "factors_from_runs", "load_cache",
           "save_cache", "predict", "estimate", "format_estimate", "missing_classes"]

CALIBRATION_FILE = "calibration.json"


@dataclass(frozen=True)
class Factor:
    """The measured cost of one class: ``factor`` worker-s per robot-s, ``overhead`` s per process,
    and ``contention``, the calibration process's wall time over its CPU time (1 when it had a
    core to itself; more when the machine was shared: the estimate on free cores divides by it)."""

    factor: float
    overhead: float
    contention: float = 1.0


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9=.-]+", "_", text).strip("_")


def calibration_tasks(tasks: Sequence[Task], seconds: float) -> list[Task]:
    """One short task per cost class of ``tasks``: its first task, ``seconds`` long, without
    checkpoints (figure ``_calibration``, named after the class)."""
    out: dict[str, Task] = {}
    for t in tasks:
        if t.cost_class in out:
            continue
        keep = [o for o in t.overrides if not o.startswith(("duration=", "checkpoint_every="))]
        out[t.cost_class] = replace(t, figure="_calibration", name=_slug(t.cost_class),
                                    overrides=(*keep, f"duration={seconds:g}", "checkpoint_every=0"),
                                    duration=float(seconds))
    return list(out.values())


def _metrics(run_dir: Path) -> dict[str, Any]:
    for p in (run_dir / "metrics.json", run_dir / "b0" / "metrics.json"):
        if p.is_file():
            return dict(json.loads(p.read_text()))
    raise FileNotFoundError(f"no metrics.json in {run_dir}")


def factors_from_runs(results: Sequence[Result], run_dirs: dict[str, Path]) -> dict[str, Factor]:
    """The factor and overhead of each calibration run (module doc).

    Args:
        results: The calibration tasks' results (their wall time from the scheduler's clock).
        run_dirs: Cost class -> its calibration run's directory.

    Raises:
        RuntimeError: A calibration run failed or simulated nothing (one line naming it).
    """
    out = {}
    for r in results:
        cls = r.task.cost_class
        if r.returncode != 0:
            raise RuntimeError(f"gso-reproduce: the calibration run of {cls} failed (exit "
                               f"{r.returncode})")
        m = _metrics(run_dirs[cls])
        sim, wall = float(m.get("sim_seconds") or 0.0), float(m.get("wall_seconds") or 0.0)
        if sim <= 0 or wall <= 0:
            raise RuntimeError(f"gso-reproduce: the calibration run of {cls} simulated nothing "
                               f"(status {m.get('status')})")
        contention = max(1.0, r.wall / r.cpu) if r.cpu else 1.0
        out[cls] = Factor(factor=wall / (r.task.robots * sim), overhead=max(0.0, r.wall - wall),
                          contention=contention)
    return out


def load_cache(out: Path) -> dict[str, Factor]:
    """The cached factors of ``<out>/calibration.json`` (empty if there is none)."""
    f = Path(out) / CALIBRATION_FILE
    if not f.is_file():
        return {}
    try:
        data = json.loads(f.read_text())
        return {k: Factor(float(v["factor"]), float(v["overhead"]),
                          float(v.get("contention", 1.0)))
                for k, v in data["classes"].items()}
    except (ValueError, KeyError, TypeError):
        return {}


def save_cache(out: Path, factors: dict[str, Factor], jobs: int, seconds: float) -> Path:
    """Merge ``factors`` into ``<out>/calibration.json`` with when and where they were measured."""
    f = Path(out) / CALIBRATION_FILE
    f.parent.mkdir(parents=True, exist_ok=True)
    data: dict[str, Any] = {"classes": {}}
    if f.is_file():
        try:
            data = json.loads(f.read_text())
        except ValueError:
            pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    for k, v in factors.items():
        data.setdefault("classes", {})[k] = {
            "factor": v.factor, "overhead": v.overhead, "contention": v.contention,
            "calibration_seconds": seconds,
            "jobs": jobs, "cores": os.cpu_count(), "machine": platform.node(),
            "load_average": [round(x, 2) for x in load],
            "measured": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())}
    tmp = f.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    tmp.replace(f)
    return f


def missing_classes(tasks: Sequence[Task], factors: dict[str, Factor]) -> list[str]:
    return sorted({t.cost_class for t in tasks} - set(factors))


def predict(task: Task, factors: dict[str, Factor], free: bool = False) -> float:
    """The predicted seconds of one worker for ``task`` (KeyError: its class is not calibrated):
    at the calibration's load, or with ``free`` on cores of its own (divided by the contention)."""
    f = factors[task.cost_class]
    return (f.factor * task.robot_seconds + f.overhead) / (f.contention if free else 1.0)


def estimate(tasks: Sequence[Task], factors: dict[str, Factor], jobs: int) -> dict[str, Any]:
    """The predicted wall time per figure (each alone on ``jobs`` workers) and of all of them.

    Returns:
        ``{"figures": {fig: {"tasks", "robots", "robot_hours", "worker_seconds", "wall_seconds",
        "longest_seconds", "wall_seconds_free"}}, "total": {...the same over every task},
        "jobs": jobs}``; ``wall_seconds_free`` is the prediction on cores free of other work.
    """
    def part(ts: Sequence[Task]) -> dict[str, Any]:
        costs = [predict(t, factors) for t in ts]
        free = [predict(t, factors, free=True) for t in ts]
        return {"tasks": len(ts), "robots": sum(t.robots for t in ts),
                "robot_hours": sum(t.robot_seconds for t in ts) / 3600,
                "worker_seconds": sum(costs), "wall_seconds": makespan(costs, jobs),
                "longest_seconds": max(costs, default=0.0),
                "wall_seconds_free": makespan(free, jobs)}

    figures = list(dict.fromkeys(t.figure for t in tasks))
    return {"figures": {f: part([t for t in tasks if t.figure == f]) for f in figures},
            "total": part(list(tasks)), "jobs": jobs}


def _hms(s: float) -> str:
    s = round(s)
    return f"{s // 3600} h {s % 3600 // 60:02d} min" if s >= 3600 else f"{s // 60} min {s % 60:02d} s"


def format_estimate(est: dict[str, Any], factors: dict[str, Factor]) -> str:
    """The estimate as the table ``--estimate`` prints."""
    lines = [f"predicted wall time on {est['jobs']} worker(s), from the calibration measured on "
             "this machine (wall: at the calibration's load; free: on cores free of other work)",
             f"{'figure':8s} {'runs':>5s} {'robots':>6s} {'robot-h':>8s} {'worker-h':>8s} "
             f"{'longest run':>12s} {'wall':>12s} {'free':>12s}"]
    for name, p in [*est["figures"].items(), ("total", est["total"])]:
        lines.append(f"{name:8s} {p['tasks']:5d} {p['robots']:6d} {p['robot_hours']:8.1f} "
                     f"{p['worker_seconds'] / 3600:8.2f} {_hms(p['longest_seconds']):>12s} "
                     f"{_hms(p['wall_seconds']):>12s} {_hms(p['wall_seconds_free']):>12s}")
    lines.append("cost factors (worker-s per robot-s; s of start-up per process; wall / CPU "
                 "time of the calibration run):")
    for k, f in sorted(factors.items()):
        lines.append(f"  {k:40s} {f.factor:8.4f}  {f.overhead:5.1f} s  {f.contention:4.2f}")
    return "\n".join(lines)
