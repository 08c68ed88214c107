"""The errors of guided homeokinesis as differentiable functions of the modules.

Every function returns one value per robot, shape ``[B]``; sum them for a scalar loss (robots are
independent, so the sum's gradient is each robot's own gradient). ``ξ``, ``x`` and targets are
held fixed (pass detached tensors), exactly as the paper's learning rules assume.

The closed forms of their descent directions, which the presets' learning steps use, are in
:mod:`gso_torch.kernels`; the tests hold them equal to these losses' autograd gradients.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn
from torch.func import jacrev

from .controller import Controller
from .linalg import clip, inv, mv, pinv
from .models import ForwardModel

__all__ = [
    "loop_jacobian",
    "time_loop_error",
    "motor_time_loop_error",
    "prediction_error",
    "motor_teaching_error",
    "sensor_teaching_error",
    "sensor_target_to_motor",
]


def loop_jacobian(controller: nn.Module, model: nn.Module, x: Tensor) -> Tensor:
    """``L = ∂ψ/∂x`` of the time loop ``ψ(x) = M(K(x), x)`` (paper Eq. 6) by ``jacrev``, ``[B, n, n]``.

    For any controller and forward model (docs/neural.md); the result stays differentiable with
    respect to the modules' parameters, so :func:`time_loop_error` can be differentiated through
    it. For the paper's controller and the linear model it equals ``A G' C + S`` (paper Eq. 7;
    :func:`gso_torch.kernels.linear_loop_jacobian`). Without a graph and faster:
    :func:`gso_torch.autograd_rule.fast_loop_jacobian`.
    """

    def psi_summed(xb: Tensor) -> Tensor:
        # Robots are independent, so d(sum_b psi_b)/dx_b is robot b's own Jacobian.
        return model(controller(xb), xb).sum(0)

    return jacrev(psi_summed)(x).permute(1, 0, 2)  # [n, B, n] -> [B, n, n]


def time_loop_error(
    controller: nn.Module, model: nn.Module, x: Tensor, xi: Tensor, lam: float = 1e-8
) -> Tensor:
    """Sensor-space time-loop error ``E = ‖L⁻¹ ξ‖² ≈ ξᵀ(LLᵀ)⁻¹ξ`` (paper Eqs. 5–7), ``[B]``.

    For any controller and forward model; differentiable with respect to their parameters
    (through :func:`loop_jacobian`). A robot whose L is not finite gets NaN.

    Args:
        controller: the controller K (its parameters receive the gradient).
        model: the forward model M, used for the loop Jacobian L = ∂M(K(x), x)/∂x.
        x: the sensor vector the prediction was made from, ``[B, n]`` (held fixed).
        xi: the prediction error ``ξ = x' − M(y, x)``, ``[B, n]`` (held fixed).
        lam: regulariser, used only where L is singular (docs/algorithm.md section 0).
    """
    v = mv(inv(loop_jacobian(controller, model, x), lam), xi)
    return (v * v).sum(-1)


def motor_time_loop_error(
    controller: Controller, model: ForwardModel, x: Tensor, xi: Tensor, lam: float = 1e-8
) -> Tensor:
    """Motor-space time-loop error of SeMoX, ``E = ‖(G'(Z) C A)⁻¹ η‖²``, ``[B]``.

    ``η = tanh(pinv(A) ξ)`` is the prediction error carried into motor space (held fixed),
    ``Z = C x + h + η`` and ``G' = diag(1 − tanh²(Z))``: the motor-space loop ``Lm = G' C A``
    (docs/algorithm.md section 3). ``−½`` its gradient is the SeMoX step ``χ (A v)ᵀ − ρ xᵀ``
    (see :func:`gso_torch.kernels.motor_tle_descent_closed_form`); the preset's update adds the
    reference's clipping and a 1e-3 regulariser of ``RRᵀ`` to that direction.
    """
    A = model.motor_response()
    if A is None:
        raise ValueError("motor_time_loop_error needs a model that is linear in y (motor_response)")
    A = A.detach()
    eta = torch.tanh(mv(pinv(A, 1e-3), xi)).detach()
    Z = controller.preactivation(x) + eta
    gp = 1.0 - torch.tanh(Z) ** 2
    Lm = gp.unsqueeze(-1) * (controller.C @ A)
    v = mv(inv(Lm, lam), eta)
    return (v * v).sum(-1)


def prediction_error(model: ForwardModel, y: Tensor, x: Tensor, x_next: Tensor) -> Tensor:
    """``‖ξ‖²`` with ``ξ = x_{t+1} − M(y_t, x_t)`` (paper Eq. 4), ``[B]``."""
    xi = x_next - model(y, x)
    return (xi * xi).sum(-1)


def motor_teaching_error(controller: Controller, x: Tensor, target: Tensor) -> Tensor:
    """``E_G = ‖y^G − K(x)‖²`` (paper Eq. 10), ``[B]``.

    ``−½ ∂E_G/∂C = δ xᵀ`` with ``δ = (y^G − y) ⊙ g'``.
    """
    d = target - controller(x)
    return (d * d).sum(-1)


def sensor_target_to_motor(A: Tensor, b: Tensor, x_target: Tensor) -> Tensor:
    """A sensor-space target as the reference maps it: ``y^G = clip_0.95(pinv(A)(x^G − b))``."""
    return clip(mv(pinv(A), x_target - b), 0.95)


def sensor_teaching_error(
    controller: Controller, model: ForwardModel, x: Tensor, x_target: Tensor
) -> Tensor:
    """Sensor teaching: the motor teaching error of the mapped target (docs/algorithm.md §2, item 3).

    ``E = ‖y^G − K(x)‖²`` with ``y^G = clip_0.95(pinv(A)(x^G − b))``, A and b held fixed.
    """
    A = model.motor_response()
    if A is None:
        raise ValueError("sensor_teaching_error needs a model that is linear in y (motor_response)")
    linear: Any = model  # the models linear in y have an offset b
    target = sensor_target_to_motor(A.detach(), linear.b.detach(), x_target)
    return motor_teaching_error(controller, x, target)
