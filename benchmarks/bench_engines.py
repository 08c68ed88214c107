"""PyBullet and MuJoCo side by side, simulated seconds per wall second.

For ARMBAND m = 13 and 40 at B = 1 and 16, in each engine at its default step and integrator
(``auto_physics_dt``: PyBullet 0.005 s at m = 13, 0.0025 s at m = 40; MuJoCo 0.00125 s; each
ring size's line is preceded by the settings the code's defaults gave):

- ``bare``: fixed servo targets (the ring at rest), physics only (``robot.bare_step()``).
- ``closed``: the closed loop robot + SeMoX with cross-motor coupling (γ 0.003, k = 1), batched
  torch agent, ``x = robot.step(agent.step(x))``.

Rates count simulated seconds of all B robots (B × simulated time) per wall second, one thread
(MuJoCo ``threads=1``, the per-core rate; ``--threads N`` steps MuJoCo's batch on N threads).
A summary line gives MuJoCo's speed-up over PyBullet per case. ``--physics-dt DT`` runs both
engines at one step instead (e.g. MuJoCo's 0.00125 s against its former 0.0025 s). Run:
``python -m benchmarks.bench_engines [--seconds 5] [--batches 1 16] [--segments 13 40]
[--physics-dt DT]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from gso_torch import GuidedAgent, SeMoX
from gso_torch.teachers import CrossMotorTeacher
from sims.robots import Armband

ENGINES = ("pybullet", "mujoco")


def rates(engine: str, m: int, batch: int, seconds: float,
          physics_dt: float | None = None, threads: int | None = 1) -> tuple[float, float]:
    """(bare, closed) simulated robot-seconds per wall second (physics_dt None: the default;
    MuJoCo on ``threads`` threads)."""
    steps = max(1, int(seconds / 0.01))
    robot = Armband(segments=m, batch_size=batch, engine=engine, physics_dt=physics_dt,
                    threads=threads)
    robot.reset(seed=0)
    robot.step(np.zeros((batch, m)))
    t0 = time.perf_counter()
    for _ in range(steps):
        robot.bare_step()
    bare = time.perf_counter() - t0
    ctrl = SeMoX(m, m, c_init=0.5, gamma_cont=0.005, gamma_teach=0.003, batch_size=batch)
    agent = GuidedAgent(ctrl, CrossMotorTeacher(m, k=1, threshold=0.4))
    x = robot.reset(seed=0)
    with torch.no_grad():
        t0 = time.perf_counter()
        for _ in range(steps):
            x = robot.step(agent.step(x))
        closed = time.perf_counter() - t0
    robot.close()
    sim = seconds * batch
    return sim / bare, sim / closed


def _settings(engine: str, m: int, physics_dt: float | None) -> str:
    """The engine, integrator (MuJoCo) and physics step ARMBAND m gets at these settings."""
    from benchmarks.bench_closed_loop import settings

    robot = Armband(segments=m, batch_size=1, engine=engine, physics_dt=physics_dt, threads=1)
    try:
        return settings(robot)
    finally:
        robot.close()


def main(argv: list[str] | None = None) -> None:
    """Print the side-by-side table and the summary line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per case")
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16])
    ap.add_argument("--segments", type=int, nargs="+", default=[13, 40])
    ap.add_argument("--physics-dt", type=float, default=None, help="one step for both engines, s")
    ap.add_argument("--threads", type=int, default=1, help="MuJoCo's threads (1: per core)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    print(
        f"{'robot':<13} {'B':>3} | {'PyBullet bare':>13} {'closed':>8} | "
        f"{'MuJoCo bare':>11} {'closed':>8} | {'bare x':>6} {'closed x':>8}   (sim-s/s)"
    )
    ups_bare, ups_closed = [], []
    for m in args.segments:
        print(f"ARMBAND m={m}: " + "; ".join(_settings(e, m, args.physics_dt) for e in ENGINES))
        for b in args.batches:
            pb = rates("pybullet", m, b, args.seconds, args.physics_dt)
            mj = rates("mujoco", m, b, args.seconds, args.physics_dt, args.threads)
            ups_bare.append(mj[0] / pb[0])
            ups_closed.append(mj[1] / pb[1])
            print(
                f"ARMBAND m={m:<3} {b:>3} | {pb[0]:>13.1f} {pb[1]:>8.1f} | {mj[0]:>11.1f} "
                f"{mj[1]:>8.1f} | {ups_bare[-1]:>5.1f}x {ups_closed[-1]:>7.1f}x",
                flush=True,
            )
    gm = lambda a: float(np.exp(np.mean(np.log(a))))  # noqa: E731
    print(
        f"summary: MuJoCo / PyBullet, geometric mean over {len(ups_bare)} cases: "
        f"bare {gm(ups_bare):.1f}x (range {min(ups_bare):.1f}–{max(ups_bare):.1f}), "
        f"closed loop {gm(ups_closed):.1f}x (range {min(ups_closed):.1f}–{max(ups_closed):.1f})"
    )


if __name__ == "__main__":
    main()
