"""Forward models ``x_{t+1} ≈ M(y_t, x_t)`` (paper Eq. 3) as batched ``nn.Module``s."""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from ._checks import positive_int
from .linalg import mv

__all__ = ["ForwardModel", "LinearForwardModel", "MLPForwardModel"]


class ForwardModel(nn.Module):
    """Base class: a batch of B forward models ``x̂' = M(y, x)``; ``forward(y [B,m], x [B,n])``."""

    n_sensors: int
    n_motors: int
    batch_size: int

    def motor_response(self) -> Tensor | None:
        """``∂M/∂y`` as a constant ``[B, n, m]`` matrix if the model is linear in y, else None."""
        return None


class LinearForwardModel(ForwardModel):
    """``x̂_{t+1} = A y_t + S x_t + b`` (paper Eq. 3 with the extended model S).

    Args:
        n_sensors: n.
        n_motors: m.
        batch_size: B robots, each with its own A, S, b.
        extended: keep the term ``S x`` (Sox's "extended model"); without it S stays 0 and is
            not learned.
        init_s: S starts as ``init_s * I`` when extended (the reference uses 0.05).
        dtype, device: tensor dtype and device.

    Shapes: ``A: [B, n, m]``, ``S: [B, n, n]``, ``b: [B, n]``.
    """

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        batch_size: int = 1,
        *,
        extended: bool = True,
        init_s: float = 0.05,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.n_sensors = positive_int("n_sensors", n_sensors)
        self.n_motors = positive_int("n_motors", n_motors)
        self.batch_size = positive_int("batch_size", batch_size)
        self.extended = bool(extended)
        eye_a = torch.eye(n_sensors, n_motors, dtype=dtype, device=device)
        self.A = nn.Parameter(eye_a.expand(batch_size, -1, -1).clone())
        s0 = init_s if extended else 0.0
        eye_s = torch.eye(n_sensors, dtype=dtype, device=device)
        self.S = nn.Parameter(s0 * eye_s.expand(batch_size, -1, -1).clone(), requires_grad=extended)
        self.b = nn.Parameter(torch.zeros(batch_size, n_sensors, dtype=dtype, device=device))

    def forward(self, y: Tensor, x: Tensor) -> Tensor:
        out = mv(self.A, y) + self.b
        if self.extended:
            out = out + mv(self.S, x)
        return out

    def motor_response(self) -> Tensor:
        return self.A


class _BatchedLinear(nn.Module):
    """B independent affine maps ``[B, i] -> [B, o]`` (one weight matrix per robot)."""

    def __init__(self, batch_size: int, d_in: int, d_out: int, *, zero: bool, dtype, device) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(d_in)
        w = torch.empty(batch_size, d_out, d_in, dtype=dtype, device=device)
        if zero:
            w.zero_()
        else:
            # Deterministic init independent of the global RNG: one generator per layer.
            g = torch.Generator(device="cpu").manual_seed(1000 * d_in + d_out)
            w.copy_((torch.rand(w.shape, generator=g, dtype=dtype) * 2 - 1) * bound)
        self.weight = nn.Parameter(w)
        self.bias = nn.Parameter(torch.zeros(batch_size, d_out, dtype=dtype, device=device))

    def forward(self, u: Tensor) -> Tensor:
        return mv(self.weight, u) + self.bias


class MLPForwardModel(ForwardModel):
    """A linear model plus a small neural network of ``(y, x)``:

    ``x̂' = A y + S x + b + W₂ tanh(W₁ [y; x] + b₁) + b₂``.

    The network's output layer starts at zero, so a fresh MLP model predicts exactly what the
    linear model predicts and learns the residual. Its loop Jacobian comes from autograd
    (``gso_torch.losses.loop_jacobian``), so the time-loop error works unchanged.

    Args:
        n_sensors, n_motors, batch_size: as for :class:`LinearForwardModel`.
        hidden: width of the hidden layer.
        extended: keep the linear ``S x`` term.
        dtype, device: tensor dtype and device.
    """

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        batch_size: int = 1,
        *,
        hidden: int = 32,
        extended: bool = True,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__()
        self.n_sensors = positive_int("n_sensors", n_sensors)
        self.n_motors = positive_int("n_motors", n_motors)
        self.batch_size = positive_int("batch_size", batch_size)
        self.hidden = positive_int("hidden", hidden)
        self.linear = LinearForwardModel(
            n_sensors, n_motors, batch_size, extended=extended, dtype=dtype, device=device
        )
        kw = dict(dtype=dtype, device=device)
        self.inner = _BatchedLinear(batch_size, n_motors + n_sensors, hidden, zero=False, **kw)
        self.outer = _BatchedLinear(batch_size, hidden, n_sensors, zero=True, **kw)

    @property
    def A(self) -> Tensor:  # the linear part, for diagnostics and sensor teaching
        return self.linear.A

    @property
    def b(self) -> Tensor:
        return self.linear.b

    def forward(self, y: Tensor, x: Tensor) -> Tensor:
        hidden = torch.tanh(self.inner(torch.cat([y, x], dim=-1)))
        return self.linear(y, x) + self.outer(hidden)
