"""Issue 28's goals, judged from what ``python -m benchmarks`` measured: met, or where the time goes.

Pure functions of the measured numbers (no timing here, so tests can feed them fabricated
numbers, tests/test_benchmarks.py):

- :func:`per_core_goal`: MuJoCo ARMBAND m = 13 closed loop at B ≥ 16, ≥ 60 sim-s/s per core at
  the default settings, judged on the rate per CPU second of a one-core run (the per-core rate
  that waiting for a shared core does not lower); where it is not met, the CPU µs of a
  robot-step by part against the budget that 60 sim-s/s leaves;
- :func:`scaling_goal`: ≥ 1.8× the one-core rate on 2 cores (0.9 × the cores elsewhere), the best
  way of using the cores (``robot.threads``, ``workers``) at every measured B ≥ 16; where it is
  not met, what each way reached, the cores the processes got and the bound the one-thread split
  puts on threads;
- :func:`reproduction_goal`: the whole paper through ``gso-reproduce`` in ≤ 2 h on free cores
  (the estimate of :mod:`sims.reproduce.calibrate`); where not, each figure's hours alone, its
  worker-hours and its longest run;
- :func:`closure_goal`: PyBullet's fast mode, speed cap acting at < 1 % of the control steps
  after the onset and the closure gap < 5 mm.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: Issue 28: sim-s/s per core, MuJoCo ARMBAND m = 13 closed loop at B >= 16.
PER_CORE_RATE = 60.0
#: Issue 28: the rate on 2 cores over the one-core rate; on N cores the goal reads 0.9 N.
SCALING_PER_CORE = 0.9
#: A ratio above this times the cores is no scaling measurement (its one-core run was slowed).
IMPLAUSIBLE = 1.05
#: Issue 28: the whole paper through the one command, hours of wall time.
REPRODUCTION_HOURS = 2.0
#: Issue 28: PyBullet's fast mode, the share of control steps the speed cap acts at.
CAP_SHARE = 0.01
#: Issue 28: PyBullet's fast mode, the closure gap, m.
CLOSURE_GAP = 0.005

PARTS = ("physics", "robot", "agent", "loop")


@dataclass(frozen=True)
class Goal:
    """One goal as judged: ``met`` None when it was not measured; ``where`` says where the time
    (or the shortfall) goes when it is not met."""

    name: str
    met: bool | None
    measured: str
    where: str = ""

    def lines(self) -> list[str]:
        """The goal as ``make bench`` prints it: ``[met]``/``[NOT met]``/``[-]``, then ``where``."""
        tag = {True: "met", False: "NOT met", None: "-"}[self.met]
        out = [f"  [{tag:7s}] {self.name}: {self.measured}"]
        if self.where:
            out.append(f"            where: {self.where}")
        return out


@dataclass(frozen=True)
class Scaling:
    """One way of using ``cores`` cores against its one-core run in the same bench run.

    ``ratio``: the measured rate over the one-core rate (wall time); ``cores_used``: the CPU time
    of the run over its wall time (None: not known); ``free_bound``: the most this way can give on
    free cores (None: no bound known); ``load``: the load average during the run."""

    way: str
    batch: int
    cores: int
    ratio: float
    cores_used: float | None = None
    free_bound: float | None = None
    load: float | None = None


def robot_step_us(parts: Mapping[str, float]) -> float:
    """CPU µs of one robot-step, all parts."""
    return sum(parts[p] for p in PARTS)


def per_core_goal(one_core: Mapping[int, Mapping[str, float]], control_dt: float = 0.01,
                  target: float = PER_CORE_RATE) -> Goal:
    """The per-core goal from the one-core MuJoCo runs at B >= 16.

    Args:
        one_core: {B: parts} with ``cpu_rate`` (sim-s per CPU second), ``closed`` (sim-s per wall
            second) and the CPU µs per robot-step of :data:`PARTS`, as
            :func:`benchmarks.bench_closed_loop.closed_parts` returns them.
        control_dt: The control step, s (a robot-step is one).
    """
    name = f"MuJoCo ARMBAND m = 13, B >= 16, one core: >= {target:g} sim-s/s per core"
    runs = {B: p for B, p in one_core.items() if B >= 16}
    if not runs:
        return Goal(name, None, "not measured (no one-core run at B >= 16)")
    B, p = max(runs.items(), key=lambda kv: kv[1]["cpu_rate"])
    total = robot_step_us(p)
    measured = (f"{p['cpu_rate']:.1f} per CPU second at B = {B} ({p['closed']:.1f} per wall second "
                f"at this load)")
    if p["cpu_rate"] >= target:
        return Goal(name, True, measured)
    budget = 1e6 * control_dt / target
    rest = total - p["physics"]
    split = (f"physics {p['physics']:.0f} µs of {total:.0f} per robot-step (robot {p['robot']:.0f}, "
             f"agent {p['agent']:.0f}, loop {p['loop']:.0f})")
    if p["physics"] >= budget:
        where = (f"{split}; {target:g} sim-s/s is {budget:.0f} µs a robot-step: the physics alone "
                 f"is {p['physics'] - budget:.0f} µs above it, so the step itself must get cheaper "
                 "(integrator, step size) before the rest counts")
    else:
        where = (f"{split}; at {budget:.0f} µs (= {target:g} sim-s/s) the physics alone would leave "
                 f"{budget - p['physics']:.0f} µs for the rest, now {rest:.0f}")
    return Goal(name, False, measured, where)


def scaling_goal(rows: Sequence[Scaling], cores: int,
                 per_core: float = SCALING_PER_CORE, ceiling: float | None = None,
                 ceiling_load: float | None = None) -> Goal:
    """The scaling goal: at every measured B >= 16 the best way reaches ``per_core × cores``.

    ``ceiling``: what the machine itself gives for ``cores`` independent copies of the bare
    physics over one copy (:func:`benchmarks.bench_closed_loop.machine_ceiling`; None: not
    measured); named where the goal is not met, as the most any split can reach here."""
    target = per_core * cores
    name = f"MuJoCo ARMBAND m = 13, B >= 16 on {cores} cores: >= {target:.1f}x the one-core rate"
    if cores < 2:
        return Goal(name, None, "not measurable on one core")
    rows = [r for r in rows if r.batch >= 16 and r.cores == cores]
    if not rows:
        return Goal(name, None, "not measured")
    # more than the cores can give measures a slowed one-core run, not the scaling: not counted
    beyond = [r for r in rows if r.ratio > IMPLAUSIBLE * cores]
    bad = [f"{r.way} at B = {r.batch}: {r.ratio:.2f}x is more than {cores} cores can give "
           "(its one-core run was slowed: not counted, run the bench again)" for r in beyond]
    rows = [r for r in rows if r not in beyond]
    if not rows:
        return Goal(name, None, "no plausible measurement", "; ".join(bad))
    batches = sorted({r.batch for r in rows})
    best = {B: max((r for r in rows if r.batch == B), key=lambda r: r.ratio) for B in batches}
    measured = ", ".join(f"B = {B}: {best[B].ratio:.2f}x ({best[B].way})" for B in batches)
    if all(best[B].ratio >= target for B in batches):
        unmeasured = {r.batch for r in beyond} - set(batches)
        return Goal(name, None if unmeasured else True, measured, "; ".join(bad))
    notes = []
    for r in sorted(rows, key=lambda r: (r.batch, r.way)):
        if best[r.batch].ratio >= target:
            continue
        why = [f"{r.way} at B = {r.batch}: {r.ratio:.2f}x"]
        if r.cores_used is not None:
            got = f"the run got {r.cores_used:.2f} of {cores} cores"
            if r.load is not None:
                got += f" at load {r.load:.1f}"
            why.append(got)
        if r.free_bound is not None:
            why.append(f"at most {r.free_bound:.2f}x on free cores (only the physics runs in "
                       "parallel)")
        notes.append(", ".join(why))
    if ceiling is not None:
        machine = (f"this machine gives {ceiling:.2f}x for {cores} independent copies of the bare "
                   "physics" + ("" if ceiling_load is None else f" (at load {ceiling_load:.1f})"))
        notes.append(machine + (f", below the goal's {target:.1f}x: no split of a run can reach it "
                                "here" if ceiling < target else ""))
    return Goal(name, False, measured, "; ".join(notes + bad))


def reproduction_goal(estimate: Mapping[str, Any] | None,
                      hours: float = REPRODUCTION_HOURS) -> Goal:
    """The whole-paper goal from :func:`sims.reproduce.calibrate.estimate`'s result (None: not
    measured), with ``kinds`` added where known: {cost class: worker-seconds at the calibration's
    load} of the whole plan."""
    name = f"the whole paper through gso-reproduce: <= {hours:g} h wall"
    if estimate is None:
        return Goal(name, None, "not measured (no estimate)")
    total = estimate["total"]
    free, wall = total["wall_seconds_free"] / 3600, total["wall_seconds"] / 3600
    measured = (f"predicted {free:.2f} h on {estimate['jobs']} free cores ({wall:.2f} h at the "
                "calibration's load)")
    if free <= hours:
        return Goal(name, True, measured)
    figs = sorted(estimate["figures"].items(), key=lambda kv: -kv[1]["wall_seconds_free"])
    where = f"each figure alone on {estimate['jobs']} free cores: " + ", ".join(
        f"{f} {p['wall_seconds_free'] / 3600:.2f} h ({p['worker_seconds'] / 3600:.2f} worker-h at "
        f"the calibration's load, longest run {p['longest_seconds'] / 60:.0f} min)" for f, p in figs)
    kinds = estimate.get("kinds") or {}
    if kinds:
        whole = sum(kinds.values()) or 1.0
        top = sorted(kinds.items(), key=lambda kv: -kv[1])[:2]
        where += "; the dearest kinds of run: " + ", ".join(
            f"{k} {w / 3600:.2f} worker-h ({w / whole:.0%})" for k, w in top)
    where += f"; {free - hours:.2f} h over the goal in all"
    return Goal(name, False, measured, where)


def closure_goal(result: Mapping[str, float] | None, note: str = "",
                 cap_share: float = CAP_SHARE, gap: float = CLOSURE_GAP) -> Goal:
    """PyBullet's fast mode from a probe's ``cap_share`` (fraction of control steps after the
    onset) and ``gap`` (largest closure gap after the onset, m); None: not measured (``note``
    says where it is)."""
    name = f"PyBullet fast mode: speed cap < {100 * cap_share:g} % of control steps, closure gap " \
           f"< {1000 * gap:g} mm"
    if result is None:
        return Goal(name, None, note or "not measured by make bench: see docs/fidelity.md")
    measured = f"cap {100 * result['cap_share']:.1f} %, gap {1000 * result['gap']:.1f} mm"
    bad = []
    if result["cap_share"] >= cap_share:
        bad.append(f"the cap acts at {100 * result['cap_share']:.1f} % of the control steps after "
                   "the onset")
    if result["gap"] >= gap:
        bad.append(f"the ring opens by {1000 * result['gap']:.1f} mm")
    if not bad:
        return Goal(name, True, measured)
    return Goal(name, False, measured, "; ".join(bad) + (f" ({note})" if note else ""))
