"""Microseconds per robot-step of the Sox and SeMoX presets against plain float64 numpy.

Run: ``python -m benchmarks.bench_agents [--quick]``. One process, one thread (as one core of a
sweep runs it), the numpy baseline measured in the same run. Goals: at B = 1 within
1.5x of numpy; at B = 256 under 5 µs per robot-step for n = 13.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from benchmarks.numpy_reference import NumpySeMoX, NumpySox
from gso_torch import CrossMotorTeacher, GuidedAgent, SeMoX, Sox


def _time(step, x, steps: int, warmup: int) -> float:
    for _ in range(warmup):
        step(x)
    best = float("inf")
    for _ in range(3):  # best of three: the least disturbed by other processes
        t0 = time.perf_counter()
        for _ in range(steps):
            step(x)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def bench(kind: str, n: int, B: int, steps: int) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    x_np = 0.2 * rng.uniform(-1, 1, (B, n))
    x_t = torch.tensor(x_np)
    if kind == "sox":
        agent = Sox(n, n, teaching=True, gamma=0.003, batch_size=B)
        ref = NumpySox(n, n, B, gamma=0.003)

        def torch_step(x):
            y = agent.step(x)
            agent.set_motor_teaching(y.roll(1, -1))

    else:
        agent = GuidedAgent(SeMoX(n, n, gamma_teach=0.003, gamma_cont=0.005, batch_size=B),
                            CrossMotorTeacher(n, k=1))
        ref = NumpySeMoX(n, n, B, gamma_teach=0.003, gamma_cont=0.005)
        torch_step = agent.step

    def numpy_step(x):
        y = ref.step(x)
        ref.set_target(np.roll(y, 1, -1))

    warm = 60
    t_torch = _time(torch_step, x_t, steps, warm)
    t_np = _time(numpy_step, x_np, steps, warm)
    return t_torch * 1e6 / B, t_np * 1e6 / B


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer steps and sizes")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    sizes = [13] if args.quick else [13, 40]
    batches = [1, 16] if args.quick else [1, 16, 256]
    print(f"{'preset':7s} {'n=m':>4s} {'B':>4s} {'torch µs/robot-step':>20s} {'numpy µs/robot-step':>20s} {'torch/numpy':>12s}")
    results = {}
    for kind in ("sox", "semox"):
        for n in sizes:
            for B in batches:
                steps = 100 if B < 256 else 30
                if args.quick:
                    steps = 30
                tt, tn = bench(kind, n, B, steps)
                results[(kind, n, B)] = (tt, tn)
                print(f"{kind:7s} {n:4d} {B:4d} {tt:20.1f} {tn:20.1f} {tt / tn:12.2f}")
    r1 = max(results[(k, 13, 1)][0] / results[(k, 13, 1)][1] for k in ("sox", "semox"))
    bmax = max(batches)
    big = max(results[(k, 13, bmax)][0] for k in ("sox", "semox"))
    print(f"summary: B=1 torch/numpy up to {r1:.2f}x (goal <= 1.5x); "
          f"B={bmax} n=13 up to {big:.1f} µs/robot-step (goal < 5 at B=256)")


if __name__ == "__main__":
    main()
