"""``python -m benchmarks`` (``make bench``): every speed number of docs/performance.md in one run,
and the goals, each printed met or not met.

1. Per engine, bare and closed-loop sim-s/s of ARMBAND m = 13 and 40 at B = 1, 16, 64 and
   TWOWHEELED at B = 64, and their ratios (:mod:`benchmarks.bench_closed_loop`).
2. µs per robot-step of the agent (SeMoX + cross-motor coupling, n = m = 13) at B = 1, 16, 256
   against plain numpy (:mod:`benchmarks.numpy_reference`, :mod:`benchmarks.bench_agents`).
   The deep agent (DeepSox with its default MLPs) against that SeMoX at B = 1 and 64
   (:func:`benchmarks.bench_neural.deep_vs_semox`).
3. MuJoCo's batch on every core: ARMBAND m = 13 at B = 16 and 64 on one thread and on all of
   the machine's, the default integrator and ``implicitfast``, with where a robot-step's time
   goes (:func:`benchmarks.bench_closed_loop.mujoco_threads`).
4. The extrapolated wall time of the full reproduction at the paper's sizes on 2 cores, per
   engine, and with the fastest faithful engine (MuJoCo: the engine whose ring rolls under
   guidance as configured, docs/fidelity.md).

``--quick``: m = 13 at B = 1 and 16 (the goals at B ≥ 16 then read B = 16), shorter runs, one
repeat. Ratios come from the same run; the machine may be shared, so rates are lower bounds.
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from benchmarks import bench_agents, bench_closed_loop, bench_neural

#: The engine the reproduction is extrapolated with (docs/fidelity.md: faithful as configured).
FAITHFUL = "mujoco"


def _goal(ok: bool, text: str) -> str:
    return f"  [{'met' if ok else 'NOT met':7s}] {text}"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="m = 13, B = 1 and 16, shorter runs")
    p.add_argument("--repeats", type=int, default=None, help="best of N per case (default 2; quick 1)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    quick = args.quick
    sizes = [13] if quick else [13, 40]
    batches = [1, 16] if quick else [1, 16, 64]
    repeats = args.repeats or (1 if quick else 2)
    seconds = 2.0 if quick else None
    engines = list(bench_closed_loop.ENGINES)
    print(f"# closed loop vs bare physics (best of {repeats}; {os.cpu_count()} cores, one thread; "
          f"load {' '.join(f'{x:.1f}' for x in os.getloadavg())})")
    rows = bench_closed_loop.measure(engines, sizes, batches, seconds, repeats)

    big = [B for B in batches if B >= 16]
    cores = bench_closed_loop.machine_cores()
    print(f"\n# MuJoCo ARMBAND m = 13 on 1 and {cores} threads (best of {repeats})")
    threaded = bench_closed_loop.mujoco_threads(big, seconds, repeats=repeats)

    print("\n# agent: SeMoX + cross-motor coupling, n = m = 13, µs per robot-step")
    print(f"{'B':>4s} {'gso_torch':>10s} {'numpy':>8s} {'ratio':>6s}")
    agent_batches = [1, 16] if quick else [1, 16, 256]
    agent = {}
    for B in agent_batches:
        steps = 30 if quick else (100 if B < 256 else 30)
        tt, tn = bench_agents.bench("semox", 13, B, steps)
        agent[B] = (tt, tn)
        print(f"{B:4d} {tt:10.1f} {tn:8.1f} {tt / tn:6.2f}")

    print("\n# deep agent: DeepSox (MLPController [32], MLPForwardModel 32) vs SeMoX + coupling, "
          "n = m = 13, µs per robot-step")
    print(f"{'B':>4s} {'DeepSox':>10s} {'SeMoX':>8s} {'ratio':>6s}")
    deep = {}
    for B in (1, 64):
        td, ts = bench_neural.deep_vs_semox(B, (10 if quick else 40) if B == 1 else (3 if quick else 10),
                                            rounds=2 if quick else 5)
        deep[B] = td / ts
        print(f"{B:4d} {td:10.1f} {ts:8.1f} {td / ts:6.2f}")

    Bs = max(batches)
    print(f"\n# full reproduction at the paper's sizes, 2 cores (one process each), B = {Bs}")
    totals = {}
    for eng in engines:
        figs = bench_closed_loop.reproduction_hours(rows, eng, Bs, 2)
        totals[eng] = sum(f[2] for f in figs)
        print(f"{eng}:")
        for name, sim_h, wall_h in figs:
            print(f"  {name:40s} {sim_h:7.1f} sim-h  {wall_h:6.2f} h wall")
        print(f"  {'full reproduction':40s} {sum(f[1] for f in figs):7.1f} sim-h  "
              f"{totals[eng]:6.2f} h wall")

    print("\n# goals")
    mj = {B: rows[("mujoco", 13, B)] for B in batches}
    pb = {B: rows[("pybullet", 13, B)] for B in batches}
    mj_rate = max(mj[B][1] for B in big)
    mj_ratio = min(mj[B][1] / mj[B][0] for B in big)
    cpu_rate = max(threaded[(B, "implicit", 1)]["cpu_rate"] for B in big)
    print(_goal(mj_rate >= 60, f"MuJoCo ARMBAND m=13 guided, B>=16: {mj_rate:.1f} sim-s/s per "
                               f"core at the default settings, {cpu_rate:.1f} per CPU second "
                               "(goal >= 60)"))
    if cores > 1:
        up = min(threaded[(B, "implicit", cores)]["closed"] / threaded[(B, "implicit", 1)]["closed"]
                 for B in big)
        print(_goal(up >= 0.9 * cores, f"MuJoCo ARMBAND m=13, B>=16 on {cores} threads: {up:.2f}x one "
                                       f"thread (goal >= {0.9 * cores:.1f}x)"))
    if mj_rate < 60:
        B = big[0]
        p1 = threaded[(B, "implicit", 1)]
        print(f"    where a robot-step goes (B={B}, one thread): physics {p1['physics']:.0f} µs, robot "
              f"{p1['robot']:.0f}, agent {p1['agent']:.0f}, loop {p1['loop']:.0f}; 60 sim-s/s is "
              f"{1e6 * 0.01 / 60:.0f} µs")
    print(_goal(mj_ratio >= 0.8, f"MuJoCo closed/bare at B>=16: {mj_ratio:.2f} (goal >= 0.8)"))
    r1 = pb[1][1] / pb[1][0]
    print(_goal(r1 >= 0.7, f"PyBullet closed/bare at B=1: {r1:.2f} (goal >= 0.7)"))
    rb = min(pb[B][1] / pb[B][0] for B in big)
    print(_goal(rb >= 0.85, f"PyBullet closed/bare at B>=16: {rb:.2f} (goal >= 0.85)"))
    a1 = agent[1][0] / agent[1][1]
    print(_goal(a1 <= 1.5, f"agent at B=1: {a1:.2f}x plain numpy (goal <= 1.5x)"))
    Ba = max(agent_batches)
    print(_goal(agent[Ba][0] <= 5.0, f"agent at B={Ba}: {agent[Ba][0]:.1f} µs per robot-step "
                                     "(goal <= 5 at B=256)"))
    print(_goal(deep[1] <= 4.0, f"deep agent at B=1: {deep[1]:.2f}x SeMoX per robot-step (goal <= 4x)"))
    print(_goal(deep[64] <= 2.0, f"deep agent at B=64: {deep[64]:.2f}x SeMoX per robot-step "
                                 "(goal <= 2x)"))
    print(_goal(totals[FAITHFUL] <= 1.5, f"full reproduction with {FAITHFUL}: "
                                         f"{totals[FAITHFUL]:.2f} h on 2 cores (goal <= 1.5 h)"))
    print("  [tests  ] nothing slower / same results: tests/test_reference.py, test_reliability.py, "
          "test_run.py")
    print(f"(benchmark wall time {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
