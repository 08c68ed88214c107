"""Issue 3 benchmark: simulated seconds per wall second of the robots, API vs bare physics.

For ARMBAND (m = 13, 40) and TWOWHEELED, B = 1 and 16, open loop (travelling wave / constant
wheel commands): ``api`` runs ``robot.step(y)`` (servo law, reads, commands, wiring); ``bare``
runs only ``stepSimulation`` on the same world (same substeps, same bodies, no commands). The
overhead is ``bare_rate / api_rate − 1``: what the robot API costs on top of the physics.
Rates count simulated seconds of all B robots (B × simulated time) per wall second.

Run: ``python -m benchmarks.bench_robots [--seconds 5]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from sims.robots import Armband, TwoWheeled


def _rates(make, m: int, batch: int, seconds: float) -> tuple[float, float]:
    steps = int(seconds / 0.01)
    i = np.arange(m)
    robot = make(batch)
    robot.reset(seed=0)
    t0 = time.perf_counter()
    for t in range(steps):
        y = (
            np.sin(2 * math.pi * 0.25 * t * 0.01 - 4 * math.pi * i / m)
            if m > 2
            else np.full(m, 0.5)
        )
        robot.step(np.broadcast_to(y, (batch, m)))
    api = time.perf_counter() - t0
    robot.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        robot.bare_step()
    bare = time.perf_counter() - t0
    robot.close()
    sim = seconds * batch
    return sim / api, sim / bare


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
    print(f"{'robot':<14} {'B':>3} {'api sim-s/s':>12} {'bare sim-s/s':>13} {'overhead':>9}")
    for name, m, make in cases:
        for b in args.batches:
            api, bare = _rates(make, m, b, args.seconds)
            print(
                f"{name:<14} {b:>3} {api:>12.1f} {bare:>13.1f} {bare / api - 1:>8.0%}", flush=True
            )


if __name__ == "__main__":
    main()
