"""The homeokinetic controller ``y = tanh(C x + h)`` (paper Eq. 2)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ._checks import positive_int
from .linalg import mv

__all__ = ["Controller"]


class Controller(nn.Module):
    """A batch of B independent controllers ``K(x) = tanh(C x + h)`` (paper Eq. 2).

    Args:
        n_sensors: n, the number of sensor values x.
        n_motors: m, the number of motor values y.
        batch_size: B, the number of independent robots; each has its own C and h.
        init_feedback: C starts as ``init_feedback * I`` (the rectangular identity for n != m).
        dtype: parameter dtype.
        device: parameter device.

    Shapes: ``C: [B, m, n]``, ``h: [B, m]``; ``forward(x: [B, n]) -> y: [B, m]``.
    """

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        batch_size: int = 1,
        *,
        init_feedback: float = 1.0,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.n_sensors = positive_int("n_sensors", n_sensors)
        self.n_motors = positive_int("n_motors", n_motors)
        self.batch_size = positive_int("batch_size", batch_size)
        eye = torch.eye(n_motors, n_sensors, dtype=dtype, device=device)
        self.C = nn.Parameter(init_feedback * eye.expand(batch_size, -1, -1).clone())
        self.h = nn.Parameter(torch.zeros(batch_size, n_motors, dtype=dtype, device=device))

    def preactivation(self, x: Tensor) -> Tensor:
        """``z = C x + h`` for ``x: [B, n]``."""
        return mv(self.C, x) + self.h

    def forward(self, x: Tensor) -> Tensor:
        """``y = tanh(C x + h)`` (Eq. 2)."""
        return torch.tanh(self.preactivation(x))
