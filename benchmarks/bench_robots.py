"""Simulated seconds per wall second of the PyBullet robots, API vs bare physics.

For ARMBAND (m = 13, 40) and TWOWHEELED, B = 1 and 16, open loop (travelling wave / constant
wheel commands): ``api`` is the rate of ``robot.step(y)`` (servo law, reads, commands, wiring);
``bare`` is the rate of the ``stepSimulation`` calls alone, timed inside the same run (same world,
same trajectory). The overhead ``bare / api − 1`` is what the robot API costs on top of the
physics. ``free`` is a second run of stepSimulation only, without any commands (the ring then
sags into a heap: other contacts, so only a rough reference). Rates count simulated seconds of
all B robots (B × simulated time) per wall second.

Run: ``python -m benchmarks.bench_robots [--seconds 5]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from sims.robots import Armband, TwoWheeled


def _rates(make, m: int, batch: int, seconds: float) -> tuple[float, float, float]:
    steps = int(seconds / 0.01)
    i = np.arange(m)
    robot = make(batch)
    robot.reset(seed=0)
    client = robot.backend.client  # PyBullet: the physics is timed around stepSimulation
    step_simulation = client.stepSimulation
    in_physics = [0.0]

    def timed() -> None:
        t = time.perf_counter()
        step_simulation()
        in_physics[0] += time.perf_counter() - t

    client.stepSimulation = timed  # instance attribute shadows BulletClient's lookup
    t0 = time.perf_counter()
    for t in range(steps):
        y = (
            np.sin(2 * math.pi * 0.25 * t * 0.01 - 4 * math.pi * i / m)
            if m > 2
            else np.full(m, 0.5)
        )
        robot.step(np.broadcast_to(y, (batch, m)))
    api = time.perf_counter() - t0
    client.stepSimulation = step_simulation
    robot.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        robot.bare_step()
    free = time.perf_counter() - t0
    robot.close()
    sim = seconds * batch
    return sim / api, sim / in_physics[0], sim / free


def main(argv: list[str] | None = None) -> None:
    """Print the throughput table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per case")
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16])
    args = ap.parse_args(argv)
    cases = [
        ("ARMBAND m=13", 13, lambda b: Armband(segments=13, batch_size=b)),
        ("ARMBAND m=40", 40, lambda b: Armband(segments=40, batch_size=b)),
        ("TWOWHEELED", 2, lambda b: TwoWheeled(batch_size=b)),
    ]
    print(f"{'robot':<14} {'B':>3} {'api':>8} {'bare':>8} {'overhead':>9} {'free':>8}  (sim-s/s)")
    for name, m, make in cases:
        for b in args.batches:
            api, bare, free = _rates(make, m, b, args.seconds)
            print(
                f"{name:<14} {b:>3} {api:>8.1f} {bare:>8.1f} {bare / api - 1:>8.0%} {free:>8.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
