"""The key behaviour of the paper on our ARMBAND, with the calibration of conf/.

ARMBAND m = 13 under SeMoX + cross-motor coupling, built from the same configs as ``gso-run``:
with a medium γ_S it starts rolling within a few simulated minutes, forward for k = 1 and backward
for k = 0, for every seed; with γ = 0 it does not start in that time (the reference simulation
needed 10–17 min), so no direction is selected. The unmarked test is CI's small variant (2 seeds,
3.5 min); the slow one runs 4 seeds for 5 min.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sims.runner.cli import build


def _run(compose_cfg, k: int, gamma: float, seconds: float, seeds: int) -> np.ndarray:
    cfg = compose_cfg("robot=armband", "robot.segments=13", "controller=semox",
                      "teacher=cross_motor", f"teacher.k={k}", f"guidance.gamma={gamma}",
                      f"batch_size={seeds}", "seed=1", hydra=False)
    robot, agent, _ = build(cfg)
    torch.set_num_threads(1)
    x = robot.reset(seed=1)
    steps = int(seconds / robot.control_dt)
    v = np.zeros((steps, seeds))
    for t in range(steps):
        x = robot.step(agent.step(x))
        v[t] = robot.state().v
        assert robot.state().closure_gap.max() < 0.1, "ring broke"
    robot.close()
    return v


def _check(compose_cfg, seconds: float, seeds: int) -> None:
    last = int(60 / 0.01)  # the last simulated minute
    fwd = _run(compose_cfg, k=1, gamma=0.003, seconds=seconds, seeds=seeds)[-last:].mean(0)
    bwd = _run(compose_cfg, k=0, gamma=0.003, seconds=seconds, seeds=seeds)[-last:].mean(0)
    free = _run(compose_cfg, k=1, gamma=0.0, seconds=seconds, seeds=seeds)[-last:].mean(0)
    print(f"last-minute mean v: k=1 {fwd}, k=0 {bwd}, gamma=0 {free}")
    assert (fwd > 0.2).all(), fwd
    assert (bwd < -0.2).all(), bwd
    assert (np.abs(free) < 0.1).all(), free


def test_guidance_selects_the_rolling_direction(compose_cfg):
    _check(compose_cfg, seconds=210.0, seeds=2)


@pytest.mark.slow
def test_guidance_selects_the_rolling_direction_more_seeds(compose_cfg):
    _check(compose_cfg, seconds=300.0, seeds=4)
