"""The Sox learning rule for any differentiable controller and forward model, by autograd.

The paper writes its rules (Eqs. 8–9) for the matrix C of ``y = tanh(C x + h)``; this module
holds them once for any controller module ``K_θ: x [B, n] -> y [B, m]`` and any forward model
``M_φ(y, x)`` (docs/neural.md):

- the loop Jacobian ``L = ∂M(K(x), x)/∂x`` (Eq. 6) without a graph (:func:`fast_loop_jacobian`;
  the differentiable one is :func:`gso_torch.losses.loop_jacobian`);
- the gradient of the time-loop error ``E = ‖L⁻¹ ξ‖²`` (Eq. 7) with respect to every controller
  parameter, by one double backward pass (:func:`tle_gradients`);
- the guidance step of Eq. 9 pulled back to the parameters (:func:`guidance_direction`);
- the whole learning step, :func:`sox_step_autograd`, which both ``Sox(backend="autograd")`` and
  :class:`gso_torch.DeepSox` run. Its updates are the kernels' own
  (:func:`gso_torch.kernels.sox_model_step`, :func:`gso_torch.kernels.guided_update`), so for
  ``tanh(C x + h)`` with the linear model it is :func:`gso_torch.kernels.sox_step` to rounding.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch import Tensor, nn
from torch.func import jacrev

from .controller import Controller
from .kernels import guided_update, sensor_space_metric, sox_model_step
from .linalg import clip, inv, mv, solve_pinv
from .losses import loop_jacobian
from .models import LinearForwardModel, MLPForwardModel

__all__ = [
    "controller_parameters",
    "fast_loop_jacobian",
    "motor_jacobian",
    "tle_gradients",
    "preactivation_pullback",
    "guidance_direction",
    "model_descent_step",
    "sox_step_autograd",
]


def controller_parameters(controller: nn.Module) -> list[Tensor]:
    """The learned parameters of a controller (those with ``requires_grad``), in module order."""
    return [p for p in controller.parameters() if p.requires_grad]


def _broadcasts(module: nn.Module) -> bool:
    """Whether a module's forward broadcasts over extra leading dimensions (``[k, B, n]`` inputs
    with ``[B, ...]`` parameters): the package's modules, and any that say so (``broadcasts``)."""
    known = (Controller, LinearForwardModel, MLPForwardModel)
    return isinstance(module, known) or bool(getattr(module, "broadcasts", False))


def _replicated_jacobian(f: Callable[[Tensor], Tensor], u: Tensor, k: int) -> Tensor:
    """``∂f(u)/∂u`` ``[B, k, d]`` for a batched ``f: [..., B, d] -> [..., B, k]``.

    ``u`` is replicated k times (``[k, B, d]``); copy i is pulled back with the i-th unit
    vector, so a single backward pass of the k-fold batch gives all k rows: no ``vmap``.
    """
    with torch.enable_grad():
        U = u.detach().expand(k, *u.shape).clone().requires_grad_(True)
        out = f(U)  # [k, B, k]
        eye = torch.eye(k, dtype=out.dtype, device=out.device)
        (G,) = torch.autograd.grad(out, U, grad_outputs=eye[:, None, :].expand_as(out))
    return G.transpose(0, 1)


def fast_loop_jacobian(controller: nn.Module, model: nn.Module, x: Tensor) -> Tensor:
    """``L`` as :func:`gso_torch.losses.loop_jacobian`, without a graph: one replicated backward
    pass where both modules broadcast (the modules of this package), else ``jacrev``."""
    if _broadcasts(controller) and _broadcasts(model):
        return _replicated_jacobian(lambda u: model(controller(u), u), x, x.shape[-1])
    with torch.no_grad():
        return loop_jacobian(controller, model, x)


def motor_jacobian(model: nn.Module, y: Tensor, x: Tensor) -> Tensor:
    """``J_y = ∂M(y, x)/∂y``, ``[B, n, m]``: A for the linear model, else by autograd."""
    response = getattr(model, "motor_response", None)
    A = response() if response is not None else None
    if A is not None:
        return A
    n = x.shape[-1]
    if _broadcasts(model):
        return _replicated_jacobian(lambda u: model(u, x.expand(n, *x.shape)), y, n)
    return jacrev(lambda yb: model(yb, x).sum(0))(y).permute(1, 0, 2)


def tle_gradients(
    controller: nn.Module, model: nn.Module, x: Tensor, xi: Tensor, lam: float = 1e-8
) -> tuple[list[Tensor], Tensor, Tensor]:
    """``∂E_TLE/∂θ`` for every learned controller parameter θ (per robot, ``[B, ...]``).

    The same gradient as differentiating :func:`gso_torch.losses.time_loop_error`, computed the
    cheap way: with ``v = L⁻¹ξ`` and ``χ = L⁻ᵀv`` held fixed, ``dE = −2 χᵀ (dL) v``, and
    ``χᵀ L v = vᵀ ∇_x (χᵀ ψ(x))`` is one vector-Jacobian product, so
    ``∂E/∂θ = −2 ∂/∂θ [vᵀ ∇_x (χᵀ ψ)]``: one double backward instead of one through all n rows
    of L. L itself is taken without a graph (:func:`fast_loop_jacobian`).

    Returns:
        ``(grads, E [B], L⁻¹ [B, n, n])``, all detached. For ``tanh(C x + h)`` and the linear
        model, ``−½ grads`` are docs/algorithm.md's ``μ vᵀ − 2 (μ ⊙ y ⊙ ζ) xᵀ`` and
        ``−2 μ ⊙ y ⊙ ζ`` (section 1).
    """
    params = controller_parameters(controller)
    x = x.detach()
    with torch.no_grad():
        Linv = inv(fast_loop_jacobian(controller, model, x), lam)
        v = mv(Linv, xi.detach())
        chi = mv(Linv.transpose(-1, -2), v)
    with torch.enable_grad():
        xg = x.requires_grad_(True)
        psi = model(controller(xg), xg)
        (gx,) = torch.autograd.grad((psi * chi).sum(), xg, create_graph=True)
        grads = torch.autograd.grad((gx * v).sum(), params, allow_unused=True)
    out = [torch.zeros_like(p) if g is None else -2.0 * g for p, g in zip(params, grads, strict=True)]
    return out, (v * v).sum(-1), Linv


def preactivation_pullback(controller: nn.Module, x: Tensor, w: Tensor) -> list[Tensor]:
    """The vector-Jacobian product ``(∂z/∂θ)ᵀ w`` per robot, for every learned parameter θ.

    ``z`` is the controller's ``preactivation(x)`` (``y = tanh(z)``). A controller without one is
    pulled back through its output: ``(∂z/∂θ)ᵀ w = (∂y/∂θ)ᵀ (w / g')`` with ``g' = 1 − y²``, the
    same for any module whose output is a tanh (and the definition of z = atanh(y) otherwise).
    """
    params = controller_parameters(controller)
    pre = getattr(controller, "preactivation", None)
    with torch.enable_grad():
        if pre is not None:
            out, vec = pre(x), w
        else:
            out = controller(x)
            vec = w / (1.0 - out.detach() ** 2).clamp_min(1e-12)
        grads = torch.autograd.grad(out, params, grad_outputs=vec, allow_unused=True)
    return [torch.zeros_like(p) if g is None else g for p, g in zip(params, grads, strict=True)]


def guidance_direction(
    controller: nn.Module, x: Tensor, y_sent: Tensor, target: Tensor, metric: Tensor
) -> list[Tensor]:
    """The preconditioned problem-specific step of Eq. 9, pulled back to every parameter.

    ``δ = (y^G − y_s) ⊙ g'`` is ``−½ ∂E_G/∂z`` of ``E_G = ‖y^G − y‖²`` (Eq. 10) at the motor
    values sent ``y_s``, with ``g' = 1 − K(x)²`` of the current controller; the step direction is
    ``(∂z/∂θ)ᵀ P δ``. For ``tanh(C x + h)`` that is ``(P δ) xᵀ`` for C and ``P δ`` for h: Eq. 9 as
    docs/algorithm.md section 2 writes it.

    Args:
        controller: the controller.
        x: ``[B, n]``, the sensors of the learning step.
        y_sent: ``[B, m]``, the motor values sent at x.
        target: ``[B, m]``, the teaching target y^G.
        metric: P ``[B, m, m]`` (e.g. ``gso_torch.kernels.sensor_space_metric(J_y, L⁻¹)``).
    """
    with torch.no_grad():
        y = controller(x)
        delta = (target - y_sent) * (1.0 - y * y)
        w = mv(metric, delta)
    return preactivation_pullback(controller, x, w)


def _rows(v: Tensor, p: Tensor) -> Tensor:
    """A ``[B]`` tensor shaped to broadcast against ``p [B, ...]``."""
    return v.reshape((-1,) + (1,) * (p.dim() - 1))


def model_descent_step(
    model: nn.Module, y_s: Tensor, x: Tensor, x_next: Tensor, eps_a: Tensor, r: float = 0.1
) -> None:
    """Eq. 4 for any model: ``φ += clip_r(ε_A (−½ ∂‖x' − M(y_s, x)‖²/∂φ))``, in place."""
    params = [p for p in model.parameters() if p.requires_grad]
    with torch.enable_grad():
        pe = ((x_next - model(y_s, x)) ** 2).sum(-1)
        grads = torch.autograd.grad(pe.sum(), params, allow_unused=True)
    for p, g in zip(params, grads, strict=True):
        if g is not None:
            p.add_(clip(_rows(eps_a, p) * (-0.5 * g), r))


def sox_step_autograd(
    controller: nn.Module,
    model: nn.Module,
    x: Tensor,
    y_s: Tensor,
    x_next: Tensor,
    *,
    eps_c: Tensor,
    eps_a: Tensor,
    gamma: Tensor,
    guide: Tensor | None,
    teach_target: Tensor,
    damping: float,
    causeaware: float,
    damping_targets: Sequence[Tensor | None],
    A0: Tensor | None,
) -> tuple[Tensor, Tensor]:
    """Sox's learning step (docs/algorithm.md section 2) for any controller and model, in place.

    With ``x = x_{t−1}``, the motor values sent ``y_s = y_{t−1}`` and ``x' = x_t``:

    1. ``ξ = x' − M(y_s, x)``; ``∂E/∂θ`` of ``E = ‖L⁻¹ξ‖²`` (Eq. 7, :func:`tle_gradients`).
    2. model (Eq. 4): for :class:`~gso_torch.LinearForwardModel` Sox's rule
       (:func:`gso_torch.kernels.sox_model_step`: causeaware ``ŷ``, cubic damping toward A0,
       ``clip_0.1``); for any other model :func:`model_descent_step`.
    3. controller (Eqs. 8–9) by :func:`gso_torch.kernels.guided_update` with Sox's conventions:
       ``θ += clip_0.05(ε_C (−½ ∂E/∂θ))``, the cubic damping toward ``damping_targets``, and for
       the robots in ``guide`` ``θ += clip_0.05(γ ε_C (∂z/∂θ)ᵀ P δ)`` with
       ``P = J_yᵀ (LLᵀ)⁻¹ J_y`` (J_y after the model step, :func:`guidance_direction`).

    Args:
        controller, model: the modules (parameters ``[B, ...]``), updated in place.
        x, y_s, x_next: ``[B, n]``, ``[B, m]``, ``[B, n]``.
        eps_c, eps_a, gamma: ``[B]``.
        guide: ``[B]`` bools, the robots whose pending target applies now, or None.
        teach_target: ``[B, m]``.
        damping: d; causeaware: c_a (linear model only).
        damping_targets: per controller parameter (in :func:`controller_parameters` order), the
            cubic damping's target or None.
        A0: the linear model's damping target (None for other models).

    Returns:
        ``(E [B], ‖ξ‖² [B])`` for the diagnostics.
    """
    K, M = controller, model
    xi = (x_next - M(y_s, x)).detach()
    grads, tle, Linv = tle_gradients(K, M, x, xi)
    y = K(x)
    if isinstance(M, LinearForwardModel):
        assert A0 is not None
        y_hat = y + causeaware * solve_pinv(M.A, xi)
        sox_model_step(M.A, M.S if M.extended else None, M.b, x, xi, y_hat, eps_a=eps_a,
                       damping=damping, A0=A0)
    else:
        model_descent_step(M, y_s, x, x_next, eps_a)
    params = controller_parameters(K)
    k = len(params)
    dirs: list[Tensor] | None = None
    g: Tensor | float = 0.0
    if guide is not None:  # ∂z/∂θ at the parameters before this step, J_y after the model step
        metric = sensor_space_metric(motor_jacobian(M, y, x), Linv)
        dirs = guidance_direction(K, x, y_s, teach_target, metric)
        g = gamma * guide
    guided_update(params, [-0.5 * gr for gr in grads], dirs, lr=eps_c, gamma=g, clips=[0.05] * k,
                  damping=[damping] * k, damping_targets=damping_targets)
    return tle, (xi * xi).sum(-1)
