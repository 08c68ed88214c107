"""Fig. 4 and Fig. 5b by hand, as a user does them on the live page, without a browser.

The run is the done-when command of docs/live.md (ARMBAND m = 13, cross-motor teacher, γ = 0 at
the start) on MuJoCo; a callback submits the page's two changes through ``run.controls`` (the
calls the page's γ slider and k buttons make): γ 0 → 0.01 at t = 10 s, k 1 → 0 at t = 200 s.
It prints the mean velocity over windows before and after each change, per seed::

    python -m benchmarks.live_by_hand 1 2 3        # about 30-60 s of one core per seed
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sims.runner.callbacks import RunCallback, RunView

GAMMA_AT, GAMMA = 1000, 0.01  # control step (10 ms each), γ
K_AT, K = 20000, 0
DURATION = 320.0
WINDOWS_S = ((0, 10), (10, 60), (60, 120), (120, 200), (200, 230), (230, 320))


class Steer(RunCallback):
    """The two changes a user makes on the page, at fixed control steps."""

    def on_step(self, run: RunView) -> None:
        if run.step == GAMMA_AT:
            run.controls.submit("guidance.gamma", GAMMA)
        if run.step == K_AT:
            run.controls.submit("teacher.k", K)


def by_hand(seed: int, out: Path) -> list[float]:
    """One steered run; the mean v (m/s) over each window of ``WINDOWS_S``."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from _live_run import compose_run  # type: ignore[import-not-found]  # the live tests' config (the done-when command)

    from sims.runner import cli

    cfg = compose_run("robot.engine=mujoco", "robot.threads=1", f"duration={DURATION}",
                      f"seed={seed}", "checkpoint_every=0")
    cli.run(cfg, out, callbacks=[Steer()])
    v = np.load(out / "timeseries.npz")["v"].reshape(-1)
    return [float(v[a * 100:b * 100].mean()) for a, b in WINDOWS_S]


def main(argv: list[str]) -> None:
    seeds = [int(s) for s in argv] or [1, 2, 3]
    rows = []
    for seed in seeds:
        rows.append((seed, by_hand(seed, Path("outputs/live_by_hand") / f"seed{seed}")))
    head = " | ".join(f"{a}-{b} s" for a, b in WINDOWS_S)
    print(f"| seed | {head} |")
    print("|---" * (len(WINDOWS_S) + 1) + "|")
    for seed, means in rows:
        print(f"| {seed} | " + " | ".join(f"{m:+.2f}" for m in means) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
