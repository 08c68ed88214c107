"""The measured cost of each kind of run on this machine, and the predicted wall time.

A task's cost (seconds of one worker) is ``factor × robot-seconds + overhead``, per cost class
(:attr:`sims.reproduce.plan.Task.cost_class`: robot kind, size, engine, physics step, batch
size). Both numbers are measured, never assumed, by :func:`calibration_tasks`' runs, on the same
number of workers as the reproduction itself (so under the same contention for the cores):

- one short run per class (``seconds`` simulated seconds, default 5, the class's batch size, its
  first task's config): ``factor = wall_seconds / (B · sim_seconds)`` from its ``metrics.json``
  (the closed loop's own wall time), ``overhead`` = the process's wall time beyond it (start-up:
  imports, building the world; the end), ``contention`` = its wall over its CPU time;
- one **rolling run** per engine (:func:`rolling_group`: robot kind, engine, step), of the
  group's class with the most robot-seconds in the plan, guided (its largest γ, at least
  :data:`ROLLING_GAMMA`) for ``rolling_seconds`` (default 70), timed only over its last
  ``window`` seconds (default 20), past the onset, where the runs spend most of their time:
  the ring rolling. The window's cost is read off the run's TensorBoard events (each dump's
  wall time and step) and the process's CPU time sampled while it ran (/proc), so it is CPU
  seconds per robot-second, not lowered or raised by the load. Its ratio to the same run's
  first ``seconds`` (:attr:`Factor.rolling`) scales every short-run factor of the group; the
  rolling run's own class takes the window's cost itself.

The first 5 s alone (before any ring rolls) under-predicted: Fig. 4 took 1.9× its free-core
prediction (docs/reproduction/README.md, "One command"). The factors are cached in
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

__all__ = ["CALIBRATION_FILE", "ROLLING_GAMMA", "Factor", "Window", "calibration_tasks",
           "factors_from_runs", "load_cache", "save_cache", "predict", "estimate",
           "format_estimate", "missing_classes", "ROLLING_WINDOW", "rolling_group", "window_cost", "tb_walls"]

CALIBRATION_FILE = "calibration.json"

#: The least γ_S of a rolling calibration run: the ring starts within ~40–50 s at 0.01
#: (docs/reproduction/README.md, Fig. 4), so its timed window is past the onset.
ROLLING_GAMMA = 0.01

#: The simulated seconds at the end of a rolling calibration run that are timed.
ROLLING_WINDOW = 20.0


@dataclass(frozen=True)
class Factor:
    """The measured cost of one class: ``factor`` worker-s per robot-s, ``overhead`` s per process,
    and ``contention``, the calibration process's wall time over its CPU time (1 when it had a
    core to itself; more when the machine was shared: the estimate on free cores divides by it)."""

    factor: float
    overhead: float
    contention: float = 1.0
    #: the rolling regime's cost over the first seconds' (CPU time, the group's rolling run):
    #: the factor is already multiplied by it; 1 where it was not measured
    rolling: float = 1.0
    #: the factor the first seconds alone gave (before the rolling correction)
    early: float | None = None


@dataclass(frozen=True)
class Window:
    """A stretch of one run: simulated seconds [t0, t1] of B robots, its wall and CPU seconds."""

    t0: float
    t1: float
    robots: int
    wall: float
    cpu: float

    @property
    def wall_factor(self) -> float:
        """Wall seconds per robot-second."""
        return self.wall / (self.robots * (self.t1 - self.t0))

    @property
    def cpu_factor(self) -> float:
        """CPU seconds per robot-second."""
        return self.cpu / (self.robots * (self.t1 - self.t0))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9=.-]+", "_", text).strip("_")


def rolling_group(cost_class: str) -> str:
    """The engine part of a cost class (robot kind, engine, step; not its size or batch):
    one rolling run measures the regime's cost ratio for every class of it."""
    return " ".join(p for p in cost_class.split() if not p.startswith(("m=", "B=")))


def _gamma(task: Task) -> float | None:
    for o in task.overrides:
        if o.startswith("guidance.gamma="):
            try:
                return float(o.split("=", 1)[1])
            except ValueError:
                return None
    return None


def calibration_tasks(tasks: Sequence[Task], seconds: float, rolling_seconds: float = 0.0,
                      ) -> list[Task]:
    """The calibration runs of ``tasks`` (figure ``_calibration``, named after the class, without
    checkpoints): one per cost class, ``seconds`` long, but for each :func:`rolling_group`'s
    class with the most robot-seconds ``rolling_seconds`` long (where that is longer) and guided
    at its largest γ, at least :data:`ROLLING_GAMMA` (module doc)."""
    classes: dict[str, list[Task]] = {}
    for t in tasks:
        classes.setdefault(t.cost_class, []).append(t)
    rolling: dict[str, str] = {}
    if rolling_seconds > seconds:
        weight = {c: sum(t.robot_seconds for t in ts) for c, ts in classes.items()}
        for c in classes:
            g = rolling_group(c)
            if g not in rolling or weight[c] > weight[rolling[g]]:
                rolling[g] = c
    out = []
    for cls, ts in classes.items():
        t, T = ts[0], float(seconds)
        keep = [o for o in t.overrides if not o.startswith(("duration=", "checkpoint_every="))]
        if rolling.get(rolling_group(cls)) == cls:
            T = float(rolling_seconds)
            gammas = [x for x in map(_gamma, ts) if x is not None]
            gamma = max([ROLLING_GAMMA, *gammas])
            keep = [o for o in keep if not o.startswith("guidance.gamma=")] + [f"guidance.gamma={gamma:g}"]
        out.append(replace(t, figure="_calibration", name=_slug(cls),
                           overrides=(*keep, f"duration={T:g}", "checkpoint_every=0"), duration=T))
    return out


def _metrics(run_dir: Path) -> dict[str, Any]:
    for p in (run_dir / "metrics.json", run_dir / "b0" / "metrics.json"):
        if p.is_file():
            return dict(json.loads(p.read_text()))
    raise FileNotFoundError(f"no metrics.json in {run_dir}")


def tb_walls(run_dir: Path) -> list[tuple[int, float]]:
    """(control step, Unix wall time) of each TensorBoard dump of a run (its first robot's
    events: every robot's are written at the same moment), sorted; empty if there are none."""
    from tensorboard.backend.event_processing.event_file_loader import EventFileLoader

    run_dir = Path(run_dir)
    tb = run_dir / "tb" if (run_dir / "tb").is_dir() else run_dir / "b0" / "tb"
    out: dict[int, float] = {}
    for f in sorted(tb.glob("events.out.tfevents.*")) if tb.is_dir() else []:
        try:
            for e in EventFileLoader(str(f)).Load():
                if e.HasField("summary") and e.step not in out:
                    out[int(e.step)] = float(e.wall_time)
        except Exception:  # a torn last record: what was read stands
            continue
    return sorted(out.items())


def _cpu_at(samples: Sequence[tuple[float, float]], when: float) -> float | None:
    """The process's CPU seconds at Unix time ``when``, interpolated between two samples."""
    for (w0, c0), (w1, c1) in zip(samples, samples[1:], strict=False):
        if w0 <= when <= w1:
            return c0 + (c1 - c0) * ((when - w0) / (w1 - w0) if w1 > w0 else 0.0)
    return None


def window_cost(walls: Sequence[tuple[int, float]], samples: Sequence[tuple[float, float]],
                step_seconds: float, robots: int, t0: float, t1: float) -> Window | None:
    """The wall and CPU seconds a run took from simulated second ``t0`` to ``t1``: the dumps
    nearest inside [t0, t1] that fall within the sampled span (None if fewer than two do)."""
    if len(samples) < 2:
        return None
    inside = [(s * step_seconds, w) for s, w in walls
              if t0 - 1e-9 <= s * step_seconds <= t1 + 1e-9 and samples[0][0] <= w <= samples[-1][0]]
    if len(inside) < 2 or inside[-1][0] <= inside[0][0]:
        return None
    (a, wa), (b, wb) = inside[0], inside[-1]
    ca, cb = _cpu_at(samples, wa), _cpu_at(samples, wb)
    if ca is None or cb is None or cb <= ca:
        return None
    return Window(a, b, robots, wb - wa, cb - ca)


def factors_from_runs(results: Sequence[Result], run_dirs: dict[str, Path],
                      seconds: float = 5.0, window: float = ROLLING_WINDOW) -> dict[str, Factor]:
    """The factor and overhead of each calibration run, rolling-corrected (module doc).

    Args:
        results: The calibration tasks' results (their wall time from the scheduler's clock,
            their CPU samples).
        run_dirs: Cost class -> its calibration run's directory.
        seconds: The short runs' length: a rolling run's first ``seconds`` are its early cost.
        window: A rolling run is timed over its last ``window`` simulated seconds.

    Raises:
        RuntimeError: A calibration run failed or simulated nothing (one line naming it).
    """
    base: dict[str, Factor] = {}
    ratio: dict[str, float] = {}
    own: dict[str, tuple[Window, Window]] = {}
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
        base[cls] = Factor(factor=wall / (r.task.robots * sim), overhead=max(0.0, r.wall - wall),
                           contention=contention)
        if r.task.duration > seconds and r.samples:
            walls = tb_walls(run_dirs[cls])
            steps = max((s for s, _ in walls), default=0)
            if steps:
                dt = sim / steps
                early = window_cost(walls, r.samples, dt, r.task.robots, 0.0, seconds)
                late = window_cost(walls, r.samples, dt, r.task.robots, sim - window, sim)
                if early is not None and late is not None:
                    ratio[rolling_group(cls)] = late.cpu_factor / early.cpu_factor
                    own[cls] = (early, late)
    out = {}
    for cls, f in base.items():
        k = ratio.get(rolling_group(cls), 1.0)
        if cls in own:  # the rolling run's class: the window's cost itself
            first, w = own[cls]
            cont = max(1.0, w.wall / w.cpu)
            out[cls] = Factor(w.cpu_factor * cont, f.overhead, cont, k, first.wall_factor)
        else:
            out[cls] = Factor(f.factor * k, f.overhead, f.contention, k, f.factor)
    return out


def load_cache(out: Path) -> dict[str, Factor]:
    """The cached factors of ``<out>/calibration.json`` (empty if there is none)."""
    f = Path(out) / CALIBRATION_FILE
    if not f.is_file():
        return {}
    try:
        data = json.loads(f.read_text())
        return {k: Factor(float(v["factor"]), float(v["overhead"]),
                          float(v.get("contention", 1.0)), float(v.get("rolling", 1.0)),
                          None if v.get("early") is None else float(v["early"]))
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
            "rolling": v.rolling, "early": v.early, "calibration_seconds": seconds,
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
    lines.append("cost factors (worker-s per robot-s, rolling; s of start-up per process; wall / "
                 "CPU time of the calibration run; the rolling regime's cost over the first "
                 "seconds'; the factor of the first seconds alone):")
    for k, f in sorted(factors.items()):
        early = f"{f.early:8.4f}" if f.early is not None else "       ?"
        lines.append(f"  {k:40s} {f.factor:8.4f}  {f.overhead:5.1f} s  {f.contention:4.2f}  "
                     f"x{f.rolling:4.2f}  {early}")
    return "\n".join(lines)
