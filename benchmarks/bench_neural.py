"""Microseconds per robot-step of the deep agent (``controller=deep``) against the linear Sox.

Run: ``python -m benchmarks.bench_neural [--quick] [--device cuda]``. One process, one thread
(as one core of a sweep runs it), every agent guided every step (a pending target, as the
cross-motor teacher keeps one), n = m = 13 (the ARMBAND). Rows:

- ``sox``: the linear preset, closed form (docs/algorithm.md section 2);
- ``sox_mlp``: the linear controller with the MLP model (Sox's autograd path);
- ``deep [w]``: :class:`gso_torch.DeepSox`, an ``MLPController`` of hidden widths w and the MLP
  model (the general autograd path of docs/neural.md).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch

from gso_torch import DeepSox, MLPForwardModel, Sox


def _time(step: Callable[[torch.Tensor], None], x: torch.Tensor, steps: int, warmup: int,
          sync: Callable[[], None]) -> float:
    for _ in range(warmup):
        step(x)
    sync()
    best = float("inf")
    for _ in range(3):  # best of three: the least disturbed by other processes
        t0 = time.perf_counter()
        for _ in range(steps):
            step(x)
        sync()
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def make(kind: str, n: int, B: int, device: str, dtype: torch.dtype):
    if kind == "sox":
        return Sox(n, n, teaching=True, gamma=0.003, batch_size=B, device=device, dtype=dtype)
    if kind == "sox_mlp":
        def model(n_, m_, batch_size, dtype, device):
            return MLPForwardModel(n_, m_, batch_size, hidden=32, dtype=dtype, device=device)

        return Sox(n, n, teaching=True, gamma=0.003, batch_size=B, model=model, device=device,
                   dtype=dtype)
    widths = tuple(int(w) for w in kind.split(" ", 1)[1].strip("[]").split(","))
    return DeepSox(n, n, teaching=True, gamma=0.003, batch_size=B, hidden=widths, device=device,
                   dtype=dtype)


def bench(kind: str, n: int, B: int, steps: int, device: str, dtype: torch.dtype) -> float:
    agent = make(kind, n, B, device, dtype)
    g = torch.Generator().manual_seed(0)
    x = (0.2 * (torch.rand(B, n, generator=g, dtype=torch.float64) * 2 - 1)).to(device, dtype)

    def step(xb: torch.Tensor) -> None:
        y = agent.step(xb)
        agent.set_motor_teaching(y.roll(1, -1))

    def sync() -> None:
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    return _time(step, x, steps, 15, sync) * 1e6 / B


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer steps and sizes")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda)")
    p.add_argument("--dtype", default="float64", choices=["float64", "float32"])
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    dtype = torch.float64 if args.dtype == "float64" else torch.float32
    batches = [1, 16] if args.quick else [1, 16, 256]
    kinds = ["sox", "sox_mlp", "deep [32]"] if args.quick else ["sox", "sox_mlp", "deep [32]", "deep [64,64]"]
    name = torch.cuda.get_device_name() if args.device.startswith("cuda") else "cpu, 1 thread"
    print(f"device: {name}, dtype {args.dtype}, n = m = 13")
    print(f"{'agent':14s} {'B':>4s} {'µs/robot-step':>14s} {'x sox':>7s}")
    base: dict[int, float] = {}
    for kind in kinds:
        for B in batches:
            steps = 5 if args.quick else (40 if B < 256 else 10)
            us = bench(kind, 13, B, steps, args.device, dtype)
            if kind == "sox":
                base[B] = us
            print(f"{kind:14s} {B:4d} {us:14.1f} {us / base[B]:7.1f}")


if __name__ == "__main__":
    main()
