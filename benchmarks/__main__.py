"""``python -m benchmarks`` (``make bench``): issue 28's numbers in one run, then its goals, each
met or not met with where the time goes.

(a) One core: per engine, ARMBAND m = 13 closed loop (``simulate`` with SeMoX + cross-motor
    coupling, γ 0.003, k = 1) at B = 16 on one thread at the code's default settings (the
    integrator and physics step it used are printed): sim-s/s per core (wall) and per CPU
    second, and the CPU µs of a robot-step by part (physics / robot / agent / loop,
    :func:`benchmarks.bench_closed_loop.closed_parts`).
(b) Scaling over the machine's cores at B = 16 and 64 (``--quick``: 16): MuJoCo
    ``robot.threads`` = cores (in one process), and ``workers`` = cores (``gso-run`` split over
    processes) for both engines, each as a ratio to its own one-core run measured just before it
    in this bench run, with the cores the run got and the load.
(c) The reproduction command's estimate (``gso-reproduce --estimate``: a calibration run of each
    kind of run, then the predicted wall time per figure; ``--quick``: 2 simulated s each).
(d) Issue 28's goals from (a)–(c) (:mod:`benchmarks.goals`).

Then the older tables: the agent against plain numpy and the deep agent against SeMoX
(``--skip-agents`` leaves them out); ``--all`` adds the closed loop against the bare physics for
m = 13 and 40 at B = 1, 16, 64 per engine (:func:`benchmarks.bench_closed_loop.measure`).
The machine may be shared: every section prints the load average; the goals read CPU-time rates
where a rate is per core and ratios measured back to back where they compare.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from benchmarks import bench_agents, bench_closed_loop, bench_neural, goals
from sims.robots.engines.mujoco import machine_cores

#: The issue's robot and batch of the per-core numbers.
SEGMENTS, BATCH = 13, 16


def _cpu_times() -> tuple[int, int] | None:
    """(steal, total) CPU ticks of the machine since boot (/proc/stat; None: not Linux)."""
    try:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


_last_cpu_times = _cpu_times()


def load() -> str:
    """The load average, and on Linux the share of CPU time the hypervisor took from this VM
    (steal) since the previous call: a shared host slows every rate printed beside it."""
    global _last_cpu_times
    text = " ".join(f"{x:.1f}" for x in os.getloadavg())
    now = _cpu_times()
    if now is not None and _last_cpu_times is not None and now[1] > _last_cpu_times[1]:
        share = (now[0] - _last_cpu_times[0]) / (now[1] - _last_cpu_times[1])
        text += f", steal {100 * share:.0f} %"
    _last_cpu_times = now
    return text


def _best(runs: list[tuple[str, dict[str, float]]]) -> tuple[str, dict[str, float]]:
    return max(runs, key=lambda r: r[1]["cpu_rate"])


def one_core(engines: list[str], seconds: Mapping[str, float], repeats: int
             ) -> dict[str, tuple[str, dict[str, float]]]:
    """(a): {engine: (settings, parts)} at B = 16, one thread, best of ``repeats`` by CPU rate."""
    print(f"\n# (a) one core: ARMBAND m = {SEGMENTS} closed loop, B = {BATCH}, threads=1 workers=1, "
          f"the default settings (best of {repeats}; load {load()})")
    print(f"{'settings':28s} {'sim-s/s per core':>16s} {'per CPU-s':>9s} | CPU µs per robot-step: "
          f"{'physics':>7s} {'robot':>6s} {'agent':>6s} {'loop':>6s} {'total':>6s} | load")
    rows = {}
    for eng in engines:
        name, p = _best([bench_closed_loop.one_core_parts(eng, BATCH, seconds[eng])
                         for _ in range(repeats)])
        rows[eng] = (name, p)
        print(f"{name:28s} {p['closed']:16.1f} {p['cpu_rate']:9.1f} | {'':22s} {p['physics']:7.0f} "
              f"{p['robot']:6.0f} {p['agent']:6.0f} {p['loop']:6.0f} {goals.robot_step_us(p):6.0f} "
              f"| {load()}")
    return rows


def scaling(batches: list[int], cores: int, threads_seconds: Mapping[int, float],
            run_seconds: Mapping[tuple[str, int], float], engines: list[str], repeats: int = 1
            ) -> tuple[list[goals.Scaling], dict[int, dict[str, float]], tuple[float, float] | None]:
    """(b): the ways of using ``cores`` cores against their one-core runs; also returns MuJoCo's
    one-thread parts per B (for the per-core goal) and the machine's own ceiling (``cores``
    copies of the bare physics over one) with the load average it was measured at (None: not
    measured)."""
    print(f"\n# (b) scaling over the machine's {cores} cores: ARMBAND m = {SEGMENTS}, each way's "
          f"rate on {cores} cores over its one-core run beside it (wall; the workers' runs best of "
          f"{repeats}, interleaved; load {load()})")
    rows: list[goals.Scaling] = []
    mujoco_one: dict[int, dict[str, float]] = {}
    if cores < 2:
        print("one core: nothing to scale over")
        return rows, mujoco_one, None
    has_workers = bench_closed_loop.workers_available()
    print(f"{'way':22s} {'B':>3s} {'1 core':>8s} {f'{cores} cores':>8s} {'ratio':>6s} "
          f"{'cores got':>9s} {'bound':>6s} (sim-s/s) | load")

    def show(way: str, B: int, one: float, many: float, used: float, bound: float | None) -> None:
        avg = os.getloadavg()[0]
        rows.append(goals.Scaling(way, B, cores, many / one, used, bound, avg))
        b = f"{bound:6.2f}" if bound is not None else f"{'-':>6s}"
        print(f"{way:22s} {B:3d} {one:8.1f} {many:8.1f} {many / one:6.2f} {used:9.2f} {b} | {load()}",
              flush=True)

    for B in batches:
        if "mujoco" in engines:
            _, p1 = bench_closed_loop.one_core_parts("mujoco", B, threads_seconds[B])
            _, pn = bench_closed_loop.one_core_parts("mujoco", B, threads_seconds[B], threads=cores)
            mujoco_one[B] = p1
            show(f"mujoco threads={cores}", B, p1["closed"], pn["closed"],
                 pn["closed"] / pn["cpu_rate"], bench_closed_loop.threads_bound(p1, cores))
            print(f"{'':22s} {'':3s} (its one-thread run: {p1['cpu_rate']:.1f} sim-s per CPU-s; CPU µs "
                  f"per robot-step: physics {p1['physics']:.0f}, robot {p1['robot']:.0f}, agent "
                  f"{p1['agent']:.0f}, loop {p1['loop']:.0f})")
        for eng in engines:
            way = f"{eng} workers={cores}"
            if not has_workers:
                print(f"{way:22s} {B:3d} workers: not available (no top-level key 'workers' in "
                      "conf/config.yaml)")
                continue
            sec = run_seconds[(eng, B)]
            ones, manys = [], []
            for _ in range(repeats):  # interleaved; the best of each (the least disturbed)
                ones.append(bench_closed_loop.gso_run_rate(eng, B, sec, workers=1))
                manys.append(bench_closed_loop.gso_run_rate(eng, B, sec, workers=cores))
            r1 = max(ones, key=lambda r: r["rate"])
            rn = max(manys, key=lambda r: r["rate"])
            show(way, B, r1["rate"], rn["rate"], rn["cores_used"], None)
    print("(ratio: wall rate over the one-core run's; cores got: CPU time over wall time of the "
          f"{cores}-core run (the workers' start-up included); bound: the most threads can give "
          "on free cores, only the physics running in parallel, from the one-thread CPU split)")
    ceiling = None
    if "mujoco" in engines:
        c = bench_closed_loop.machine_ceiling(cores)
        ceiling = (c["ratio"], os.getloadavg()[0])
        print(f"the machine's ceiling: {cores} independent copies of the bare physics (one ring's "
              f"mj_step, one process each) {c['together_us']:.1f} µs a step against "
              f"{c['alone_us']:.1f} alone: {c['ratio']:.2f}x (best of 3, interleaved) | {load()}")
    return rows, mujoco_one, ceiling


def reproduction_estimate(calibration_seconds: float, out: Path, jobs: int,
                          rolling: bool = True) -> dict[str, Any] | None:
    """(c): ``gso-reproduce --estimate --recalibrate`` on ``jobs`` workers, printed; its result
    (:func:`sims.reproduce.calibrate.estimate`), None where it failed (the reason printed).
    ``rolling`` False: the short calibration runs only (``--rolling-seconds 0``: the cost before
    the rings roll, a lower bound)."""
    import inspect

    from sims.reproduce import calibrate as cal
    from sims.reproduce import cli
    from sims.reproduce.plan import build_plan, parse_figures

    kw: dict[str, Any] = {}
    if not rolling and "rolling_seconds" in inspect.signature(cli._calibrate).parameters:
        kw["rolling_seconds"] = 0.0
    print(f"\n# (c) the reproduction command's estimate (gso-reproduce --estimate --recalibrate"
          f"{' --rolling-seconds 0' if kw else ''}, {calibration_seconds:g} simulated s per "
          f"calibration run, {jobs} workers; load {load()})")
    tasks = build_plan(parse_figures(None))
    try:
        factors = cli._calibrate(tasks, out, jobs, calibration_seconds, recalibrate=True, **kw)
    except Exception as e:  # a failed calibration is reported, the rest of the bench goes on
        print(f"not measured: the calibration failed: {e}")
        return None
    est = cal.estimate(tasks, factors, jobs)
    print(cal.format_estimate(est, factors))
    try:
        from sims.reproduce.plan import FIGURE_ENGINES
    except ImportError:  # a plan without its engine table
        FIGURE_ENGINES = {}
    print("each figure's engine: " + "; ".join(
        f"{f} {' '.join(FIGURE_ENGINES[f].overrides) or 'PyBullet (default)'}"
        for f in est["figures"] if f in FIGURE_ENGINES))
    kinds: dict[str, float] = {}
    for t in tasks:
        kinds[t.cost_class] = kinds.get(t.cost_class, 0.0) + cal.predict(t, factors)
    return {**est, "kinds": kinds}


def closure(seconds: float | None) -> goals.Goal:
    """PyBullet's fast mode (issue 28) by :func:`benchmarks.pybullet_closure.probe` at the code's
    default closure: ARMBAND m = 13, γ_S 0.01, k = 1, seeds 211-212 for ``seconds`` simulated s
    (None: not run; docs/fidelity.md has the probe's measurements)."""
    where = "docs/fidelity.md (python -m benchmarks.pybullet_closure)"
    if seconds is None:
        return goals.closure_goal(None, f"not measured by make bench --quick: see {where}")
    print(f"\n# PyBullet's fast mode: ARMBAND m = 13, γ_S 0.01, k = 1, seeds 211-212, {seconds:g} s, "
          f"the default closure (benchmarks.pybullet_closure; load {load()})")
    try:
        from benchmarks import pybullet_closure
    except ImportError:
        return goals.closure_goal(None, f"not measured by make bench: see {where}")
    try:
        with tempfile.TemporaryDirectory(prefix="bench-closure-") as tmp:
            rows = pybullet_closure.probe("default", 211, 2, seconds, None, True, Path(tmp), [])
    except Exception as e:  # the probe's failure is reported, the rest of the bench goes on
        print(f"not measured: the probe failed: {type(e).__name__}: {e}")
        return goals.closure_goal(None, f"the probe failed ({type(e).__name__}); see {where}")
    for r in rows:
        print(f"seed {r['seed']}: onset {r['onset_s']} s, cap share {r.get('cap_share')}, gap max "
              f"{r.get('gap_max_mm')} mm, 2nd-half v {r['v_2nd_half']}, blow-up {r['blowup_s']}")
    rolled = [r for r in rows if "cap_share" in r]
    if not rolled:
        return goals.closure_goal(None, f"no ring started within {seconds:g} s; see {where}")
    return goals.closure_goal({"cap_share": max(r["cap_share"] for r in rolled),
                               "gap": 1e-3 * max(r["gap_max_mm"] for r in rolled)},
                              f"worst of seeds {', '.join(str(r['seed']) for r in rolled)}")


def older_tables(quick: bool) -> None:
    """The agent against numpy and the deep agent against SeMoX (docs/performance.md)."""
    print(f"\n# agent: SeMoX + cross-motor coupling, n = m = 13, µs per robot-step (load {load()})")
    print(f"{'B':>4s} {'gso_torch':>10s} {'numpy':>8s} {'ratio':>6s}")
    for B in [1, 16] if quick else [1, 16, 256]:
        tt, tn = bench_agents.bench("semox", 13, B, 30 if quick or B == 256 else 100)
        print(f"{B:4d} {tt:10.1f} {tn:8.1f} {tt / tn:6.2f}")
    print("\n# deep agent: DeepSox (MLPController [32], MLPForwardModel 32) vs SeMoX + coupling, "
          f"n = m = 13, µs per robot-step (load {load()})")
    print(f"{'B':>4s} {'DeepSox':>10s} {'SeMoX':>8s} {'ratio':>6s}")
    for B in (1, 64):
        steps = (10 if quick else 40) if B == 1 else (3 if quick else 10)
        td, ts = bench_neural.deep_vs_semox(B, steps, rounds=2 if quick else 5)
        print(f"{B:4d} {td:10.1f} {ts:8.1f} {td / ts:6.2f}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true",
                   help="scaling at B = 16 only, shorter runs, one repeat, a 2-s calibration "
                   "without the rolling runs, no closure probe")
    p.add_argument("--repeats", type=int, default=None, help="best of N in (a) (default 2; quick 1)")
    p.add_argument("--calibration-seconds", type=float, default=None,
                   help="simulated s per calibration run of (c) (default 5; quick 2)")
    p.add_argument("--skip-estimate", action="store_true", help="leave (c) out")
    p.add_argument("--closure-seconds", type=float, default=None,
                   help="simulated s of PyBullet's fast-mode probe (default 150; quick: not run)")
    p.add_argument("--skip-agents", action="store_true", help="leave the agents' tables out")
    p.add_argument("--all", action="store_true",
                   help="also the closed loop against the bare physics, m = 13/40, B = 1/16/64")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    quick = args.quick
    cores = machine_cores()
    engines = list(bench_closed_loop.ENGINES)
    repeats = args.repeats or (1 if quick else 2)
    print(f"# make bench (issue 28){' --quick' if quick else ''}: "
          f"{dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, {cores} cores, load {load()}")

    rows = one_core(engines, {"mujoco": 2.0 if quick else 4.0, "pybullet": 1.0 if quick else 2.0},
                    repeats)

    batches = [BATCH] if quick else [BATCH, 64]
    run_seconds = {("mujoco", 16): 5.0 if quick else 8.0, ("mujoco", 64): 3.0,
                   ("pybullet", 16): 2.0 if quick else 3.0, ("pybullet", 64): 1.0}
    scaled, mujoco_one, ceiling = scaling(batches, cores, {16: 2.0 if quick else 4.0, 64: 1.5},
                                          run_seconds, engines, repeats)

    est = None
    if not args.skip_estimate:
        seconds = args.calibration_seconds or (2.0 if quick else 5.0)
        if quick:  # a short calibration must not replace the cache make reproduce reads
            with tempfile.TemporaryDirectory(prefix="bench-reproduce-") as tmp:
                est = reproduction_estimate(seconds, Path(tmp), cores, rolling=False)
        else:
            est = reproduction_estimate(seconds, Path("outputs/reproduce"), cores)

    fast = args.closure_seconds or (None if quick else 150.0)
    closed_ring = closure(fast)

    one = {B: p for B, p in mujoco_one.items()}
    if "mujoco" in rows:
        a = rows["mujoco"][1]
        one[BATCH] = max((a, one.get(BATCH, a)), key=lambda q: q["cpu_rate"])
    print(f"\n# GOALS (issue 28; load {load()})")
    ratio, ratio_load = ceiling or (None, None)
    for goal in (goals.per_core_goal(one),
                 goals.scaling_goal(scaled, cores, ceiling=ratio, ceiling_load=ratio_load),
                 goals.reproduction_goal(est), closed_ring):
        print("\n".join(goal.lines()))
    print("  [tests  ] nothing less faithful: docs/fidelity.md section 5 (the targets at the "
          "default settings); tests/test_reference.py, test_run.py (batched == alone, bitwise "
          "resume), test_reliability.py")

    if not args.skip_agents:
        older_tables(quick)
    if args.all:
        print(f"\n# closed loop vs bare physics (best of {repeats}; one thread; load {load()})")
        bench_closed_loop.measure(engines, [13, 40], [1, 16, 64], None, repeats)
    import resource

    cpu = sum(getattr(resource.getrusage(who), f) for who in
              (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN) for f in ("ru_utime", "ru_stime"))
    print(f"\n(benchmark wall time {time.perf_counter() - t0:.0f} s, CPU time {cpu:.0f} s with its "
          f"subprocesses; load {load()})")


if __name__ == "__main__":
    main()
