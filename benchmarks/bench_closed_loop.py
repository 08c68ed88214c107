"""Benchmark: the closed loop as ``gso-run`` runs it, against bare physics of the same world.

For ARMBAND m = 13 and 40 at B = 1, 16, 64 (``--quick``: m = 13, B = 1 and 16):

- ``bare``: the ``stepSimulation`` calls alone, timed inside the closed-loop run (the same world
  on the same trajectory: bare physics without our servo law, agent, metrics or logs);
- ``closed``: robot + batched SeMoX agent + cross-motor teacher + series/metrics + TensorBoard
  logging, i.e. :func:`sims.runner.loop.simulate` with the experiment's settings, writing to a temp dir;
- their ratio, and simulated seconds (of all B robots) per wall second per core.

Then the wall time of each paper figure at full size on this machine, extrapolated from the
measured closed-loop rate at the batch size the experiment configs use, with the 2 cores of this
machine running 2 processes, and the sum: the full reproduction.

Run: ``python -m benchmarks.bench_closed_loop [--quick] [--seconds S]``.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import torch

from gso_torch import GuidedAgent, SeMoX
from gso_torch.teachers import CrossMotorTeacher
from sims.robots import Armband
from sims.runner.loop import RunSpec, simulate

#: (figure, robot segments list, runs, duration s) per docs/reproduction/README.md
FIGURES = [
    ("fig2 (TWOWHEELED, 6 γ × 5 × 20 min)", None, 6 * 5, 1200.0),
    ("fig4 (8 γ × 5 × 30 min)", [13], 8 * 5, 1800.0),
    ("fig5 (8 γ × 5 × 30 min)", [13], 8 * 5, 1800.0),
    ("fig6a (14 l × 20 × 10 min)", [13], 14 * 20, 600.0),
    ("fig6b (9 m × 20 × 10 min)", [6, 8, 10, 13, 16, 20, 25, 30, 40], 20, 600.0),
]


def _timed_physics(robot) -> list[float]:
    """Shadow the client's stepSimulation with a timed one; returns the accumulator."""
    step_simulation = robot.backend.client.stepSimulation
    spent = [0.0]

    def timed() -> None:
        t = time.perf_counter()
        step_simulation()
        spent[0] += time.perf_counter() - t

    robot.backend.client.stepSimulation = timed
    return spent


def run_closed(robot, agent, gamma: float, seconds: float) -> tuple[float, float]:
    """(bare, closed) simulated seconds of all robots per wall second of ``simulate``'s loop."""
    B = robot.batch_size
    spent = _timed_physics(robot)
    with tempfile.TemporaryDirectory() as tmp:
        dirs = [Path(tmp) / f"b{b}" for b in range(B)]
        for d in dirs:
            d.mkdir()
        spec = RunSpec(duration=seconds, seed=1, gammas=[gamma] * B, run_dirs=dirs,
                       checkpoint_dir=Path(tmp), progress=False, figure_every=0.0)
        simulate(robot, agent, getattr(agent, "teacher", None), spec)
        loop_wall = json.loads((dirs[0] / "metrics.json").read_text())["wall_seconds"]
    robot.close()
    return seconds * B / spent[0], seconds * B / loop_wall


def armband_rates(m: int, B: int, seconds: float) -> tuple[float, float]:
    robot = Armband(segments=m, batch_size=B)
    agent = GuidedAgent(SeMoX(m, m, c_init=0.5, gamma_cont=0.005, gamma_teach=0.003, batch_size=B),
                        CrossMotorTeacher(m, k=1))
    return run_closed(robot, agent, 0.003, seconds)


def twowheeled_rates(B: int, seconds: float) -> tuple[float, float]:
    from gso_torch import PairwiseTeacher, Sox
    from sims.robots import TwoWheeled

    robot = TwoWheeled(batch_size=B)
    agent = GuidedAgent(Sox(2, 2, teaching=True, gamma=0.01, batch_size=B), PairwiseTeacher())
    return run_closed(robot, agent, 0.01, seconds)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="m = 13 only, B = 1 and 16")
    p.add_argument("--seconds", type=float, default=None, help="simulated seconds per measurement")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    sizes = [13] if args.quick else [13, 40]
    batches = [1, 16] if args.quick else [1, 16, 64]
    rows = {}
    print(f"{'robot':14s} {'B':>3s} {'bare sim-s/s':>13s} {'closed sim-s/s':>15s} {'closed/bare':>12s}")
    for m in sizes:
        for B in batches:
            sec = args.seconds or (4.0 if B == 1 else 1.0 if B <= 16 else 0.4)
            bare, closed = armband_rates(m, B, sec)
            rows[(m, B)] = (bare, closed)
            print(f"{'ARMBAND m=' + str(m):14s} {B:3d} {bare:13.1f} {closed:15.1f} {closed / bare:12.2f}")
    tw_bare, tw = twowheeled_rates(16, args.seconds or 4.0)
    print(f"{'TWOWHEELED':14s} {16:3d} {tw_bare:13.1f} {tw:15.1f} {tw / tw_bare:12.2f}")

    cores = os.cpu_count() or 1
    B_sweep = max(batches)
    print(f"\nFull-size figures on this machine ({cores} cores, one process per core, "
          f"closed loop at B = {B_sweep} where it applies):")
    total = 0.0
    for name, segs, runs, dur in FIGURES:
        if segs is None:
            rate = tw
            sim = runs * dur
        else:
            sim = 0.0
            wall_core = 0.0
            for mm in segs:
                mm_key = min(sizes, key=lambda s: abs(s - mm))
                rate_m = rows[(mm_key, B_sweep)][1] * (mm_key / mm)  # cost ∝ m at fixed B
                wall_core += runs * dur / rate_m
                sim += runs * dur
            rate = sim / wall_core
        hours = sim / rate / cores / 3600
        total += hours
        print(f"  {name:40s} {sim / 3600:7.1f} sim-h  {hours:6.2f} h wall")
    print(f"  {'full reproduction':40s} {'':>7s}        {total:6.2f} h wall")
    r1 = rows[(13, 1)]
    rb = rows[(13, B_sweep)]
    print(f"summary: ARMBAND m=13 closed loop {rb[1]:.1f} sim-s/s/core at B={B_sweep} "
          f"(goal >= 100), closed/bare {rb[1] / rb[0]:.2f} at B={B_sweep} (goal >= 0.8), "
          f"{r1[1] / r1[0]:.2f} at B=1 (goal >= 0.6); full reproduction {total:.1f} h (goal < 2 h)")



if __name__ == "__main__":
    main()
