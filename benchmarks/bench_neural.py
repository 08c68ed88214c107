"""Microseconds per robot-step of the deep agent (``controller=deep``) against the linear Sox.

Run: ``python -m benchmarks.bench_neural [--quick] [--device cuda]``. One process, one thread
(as one core of a sweep runs it), every agent guided every step (a pending target, as the
cross-motor teacher keeps one), n = m = 13 (the ARMBAND). Rows:

- ``sox``: the linear preset, closed form (docs/algorithm.md section 2);
- ``sox_mlp``: the linear controller with the MLP model (Sox's autograd path);
- ``deep [w]``: :class:`gso_torch.DeepSox`, an ``MLPController`` of hidden widths w and the MLP
  model, in closed form (:mod:`gso_torch.deep_kernel`, the default);
- ``deep_ag [w]``: the same agent by the general autograd step (``backend="autograd"``).

:func:`deep_vs_semox` is ``make bench``'s deep-agent section: DeepSox with its defaults against
SeMoX with the cross-motor coupling (the agent of ``make bench``'s agent section), both timed in
the same loop, alternately, so that the ratio holds on a shared machine.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import torch

from gso_torch import CrossMotorTeacher, DeepSox, GuidedAgent, MLPForwardModel, SeMoX, Sox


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
    backend = "autograd" if kind.startswith("deep_ag") else "auto"
    return DeepSox(n, n, teaching=True, gamma=0.003, batch_size=B, hidden=widths, device=device,
                   dtype=dtype, backend=backend)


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


def deep_vs_semox(B: int, steps: int, rounds: int = 5, n: int = 13) -> tuple[float, float]:
    """µs per robot-step of DeepSox (defaults: MLPController [32], MLPForwardModel 32, guided
    every step) and of SeMoX with the cross-motor coupling, at n = m, best of ``rounds``
    alternating rounds of ``steps`` steps after 60 warm-up steps each."""
    g = torch.Generator().manual_seed(0)
    x = 0.2 * (torch.rand(B, n, generator=g, dtype=torch.float64) * 2 - 1)
    deep = DeepSox(n, n, teaching=True, gamma=0.003, batch_size=B)
    semox = GuidedAgent(SeMoX(n, n, gamma_teach=0.003, gamma_cont=0.005, batch_size=B),
                        CrossMotorTeacher(n, k=1))

    def deep_step() -> None:
        deep.set_motor_teaching(deep.step(x).roll(1, -1))

    def semox_step() -> None:
        semox.step(x)

    best = [float("inf"), float("inf")]
    for _ in range(60):
        deep_step()
        semox_step()
    for _ in range(rounds):
        for i, step in enumerate((deep_step, semox_step)):
            t0 = time.perf_counter()
            for _ in range(steps):
                step()
            best[i] = min(best[i], (time.perf_counter() - t0) / steps)
    return best[0] * 1e6 / B, best[1] * 1e6 / B


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer steps and sizes")
    p.add_argument("--device", default="cpu", help="torch device (cpu, cuda)")
    p.add_argument("--dtype", default="float64", choices=["float64", "float32"])
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    dtype = torch.float64 if args.dtype == "float64" else torch.float32
    batches = [1, 16] if args.quick else [1, 16, 256]
    kinds = ["sox", "sox_mlp", "deep [32]", "deep_ag [32]"]
    if not args.quick:
        kinds.append("deep [64,64]")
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
