"""The benchmarks' numpy baseline is the same rule as the torch presets (an independent oracle)."""

from __future__ import annotations

import numpy as np
import torch

from benchmarks.numpy_reference import NumpySeMoX, NumpySox
from gso_torch import SeMoX, Sox


def test_numpy_semox_and_sox_equal_torch_presets_batched():
    B, n, steps = 3, 6, 300
    rng = np.random.default_rng(0)
    pairs = [
        (NumpySeMoX(n, n, B, c_init=0.9, gamma_teach=0.01, gamma_cont=0.005),
         SeMoX(n, n, c_init=0.9, gamma_teach=0.01, gamma_cont=0.005, batch_size=B)),
        (NumpySox(n, n, B, gamma=0.01), Sox(n, n, teaching=True, gamma=0.01, batch_size=B)),
    ]
    for ref, agent in pairs:
        x = np.zeros((B, n))
        for _ in range(steps):
            y_ref = ref.step(x)
            y = agent.step(torch.tensor(x)).numpy()
            np.testing.assert_allclose(y, y_ref, atol=1e-9)
            target = np.roll(y, 1, axis=-1)
            ref.set_target(target)
            agent.set_motor_teaching(torch.tensor(target))
            x = 0.8 * y + 0.1 * x + 0.05 * rng.uniform(-1, 1, (B, n))
