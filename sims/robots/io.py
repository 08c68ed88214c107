"""What every engine's robot shares: the motor-vector check and the sensor wiring.

One implementation for PyBullet and MuJoCo, so that the wiring of the paper's runs
(``x = w · y_{t−1} + (1 − w) · (s + noise)``, coloured or white noise; :class:`WiringSpec`)
means exactly the same in both engines.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch

from .description import WiringSpec

__all__ = ["check_motors", "wire_sensors"]


def check_motors(y: torch.Tensor | np.ndarray, batch_size: int, n_motors: int) -> np.ndarray:
    """Motor values as a float64 ``[B, m]`` array clipped to [−1, 1]; bad input raises ValueError."""
    if isinstance(y, torch.Tensor):
        arr = y.detach().to("cpu", torch.float64).numpy()
    else:
        try:
            arr = np.asarray(y, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"y must be a numeric array, got {type(y).__name__}") from None
    if arr.ndim == 1 and batch_size == 1:
        arr = arr[None, :]
    if arr.shape != (batch_size, n_motors):
        raise ValueError(f"y must have shape [{batch_size}, {n_motors}], got {list(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("y contains NaN or inf")
    return np.clip(arr, -1.0, 1.0)


def wire_sensors(
    s: np.ndarray,
    wiring: WiringSpec,
    noise: np.ndarray,
    draws: Callable[[], np.ndarray],
    last_y: np.ndarray,
) -> tuple[torch.Tensor, np.ndarray]:
    """What the controller reads from the scaled sensors ``s`` ``[B, n]``.

    Returns ``(x, noise)``: ``x = w · y_{t−1} + (1 − w) · (s + noise)`` as a float64 tensor, and
    the updated noise state (coloured: ``n ← n + √0.1 · U(−1,1) · strength − 0.1 n``; white:
    ``strength · U(−1, 1)``); ``draws()`` returns this step's draws ``U(−1, 1)`` [B, n], robot b's
    from its own generator (:meth:`sims.robots.base.BatchedRobot._uniform`).
    """
    if wiring.enabled:
        if wiring.noise_strength > 0.0:
            u = draws()
            if wiring.noise == "coloured":
                noise = noise + math.sqrt(0.1) * u * wiring.noise_strength - 0.1 * noise
            else:
                noise = wiring.noise_strength * u
            s = s + noise
        if wiring.efference_weight > 0.0:
            s = wiring.efference_weight * last_y + (1.0 - wiring.efference_weight) * s
    return torch.from_numpy(np.ascontiguousarray(s, dtype=np.float64)), noise
