"""Milliseconds per picture of a run's figures (docs/performance.md, "The figures of a run").

Run: ``python -m benchmarks.bench_figures [--repeats N]``. One process: the recorder's C heat
map (13 × 13) and trajectory (open floor, arena) into a TensorBoard writer, ``run.png`` of a run
of 120 s with k, and the checksum of a 100-kB record (ours, TensorBoard's). Each is the median of
``--repeats`` after one warm-up. The "before" column of the docs is this script run with an
earlier commit's code first on ``PYTHONPATH``; its parts use only ``Recorder.heatmap``,
``Recorder.trajectory``, ``plot_run`` and ``masked_crc32c``, which that code has too.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def median_ms(f: Callable[[], object], repeats: int) -> float:
    """The median wall time of ``f()`` over ``repeats`` calls after one warm-up, ms."""
    f()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args(argv)

    from tensorboard.compat.tensorflow_stub.pywrap_tensorflow import masked_crc32c as slow_crc

    from sims.plots import plot_run
    from sims.runner.recorder import Recorder, masked_crc32c

    rng = np.random.default_rng(0)
    C = rng.normal(size=(13, 13))
    xy = np.cumsum(rng.normal(size=(4000, 2)), 0) * 0.01
    record = rng.integers(0, 256, 100_000, dtype=np.uint8).tobytes()
    with tempfile.TemporaryDirectory(prefix="bench_figures_") as tmp:
        d = Path(tmp)
        run = d / "run"
        run.mkdir()
        steps = 12_000
        np.savez(run / "timeseries.npz", dt=0.01, v=np.cumsum(rng.normal(size=steps)) * 0.01,
                 k=(np.arange(steps) // 3000 % 2).astype(np.int8),
                 com_xy=np.cumsum(rng.normal(size=(steps, 2)), 0) * 0.01)
        rec = Recorder(d / "tb", step_seconds=0.01)
        # new data each call (the colour limits, the fitted limits change as in a run)
        rows = {
            "C heat map (13 x 13)": lambda: rec.heatmap(
                "C", C * rng.uniform(0.5, 2.0), 1, title="C at t = 60 s"),
            "trajectory, open floor": lambda: rec.trajectory(
                "T", xy * rng.uniform(0.5, 2.0), 1),
            "trajectory in an arena": lambda: rec.trajectory(
                "A", xy, 1, bounds=((-2.0, 2.0), (-2.0, 2.0))),
            "run.png (120 s, k)": lambda: plot_run(run, d / "run.png"),
            "checksum of 100 kB": lambda: masked_crc32c(record),
            "checksum of 100 kB, TensorBoard's": lambda: slow_crc(record),
        }
        got = {name: median_ms(f, args.repeats) for name, f in rows.items()}
        rec.close()
    for name, ms in got.items():
        print(f"{name:36s} {ms:8.2f} ms")
    return got


if __name__ == "__main__":
    main()
