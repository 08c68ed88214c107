"""DeepSox's learning step in closed form, for :class:`~gso_torch.MLPController` and
:class:`~gso_torch.MLPForwardModel` (docs/neural.md, "The closed form of the MLPs").

The same rule as :func:`gso_torch.autograd_rule.sox_step_autograd` (tested equal to 1e-10),
written out for tanh layers over an array namespace (:data:`gso_torch.kernels.NUMPY` on CPU, as
the presets' kernels, or :data:`~gso_torch.kernels.TORCH`): no graph, no backward pass.

The controller ``u_0 = x``, ``u_k = tanh(W_k u_{k−1} + c_k)``, ``z = C x + h + W_out u_L``,
``y = tanh(z)``; the model ``ψ(y, x) = A y + S x + b + W₂ q + b₂`` with
``q = tanh(W₁ [y; x] + b₁)``. Then, with ``D_k = diag(1 − u_k²)``, ``g' = 1 − y²`` and
``Q = diag(1 − q²)``:

- the loop Jacobian (Eq. 6) ``L = J_y K' + J_x``, ``K' = diag(g') (C + W_out D_L W_L ⋯ D_1 W_1)``,
  ``J_y = A + W₂ Q W₁ʸ``, ``J_x = S + W₂ Q W₁ˣ``;
- the time-loop error's descent (Eqs. 7–8): with ``v = L⁻¹ξ`` and ``χ = L⁻ᵀv`` held fixed,
  ``−½ ∂E/∂θ = ∂/∂θ [χᵀ L v]`` and ``L v`` is the tangent of the loop along v (a forward pass
  of the pair value, tangent), so the descent is one hand-written reverse pass through it;
- the model's descent (Eq. 4) and the guidance pullback ``(∂z/∂θ)ᵀ P δ`` (Eq. 9) are the usual
  backward passes of a tanh network, written out.

The updates are the kernels' own: :func:`gso_torch.kernels.guided_update` with Sox's clips and
damping, and ``clip_0.1`` for the model.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from .kernels import TORCH, ArrayOps, guided_update, sensor_space_metric

__all__ = ["DeepArrays", "mlp_act", "deep_sox_step"]

class DeepArrays:
    """The arrays of DeepSox's closed-form step, all of one kind (numpy or torch).

    Built from flat names (what :meth:`gso_torch.DeepSox._state_arrays` returns): the controller's
    ``layer{k}_W [B, w_k, w_{k−1}]`` and ``layer{k}_b [B, w_k]``, ``C [B, m, n]`` (only with the
    skip path), ``W_out [B, m, w_L]``, ``h [B, m]``; the model's ``A, S`` (only when extended),
    ``b, W1, b1, W2, b2``; the history ``x, y_s``; ``eps_c, eps_a, gamma`` ``[B]``; ``C0`` (the
    damping target of C, with the skip path); ``teach_target``; the outputs ``diag_tle,
    diag_pe`` ``[B]`` and ``gain [B, m, n]``.
    """

    def __init__(self, **a: Any) -> None:
        depth = sum(1 for k in a if k.startswith("layer") and k.endswith("_W"))
        self.W = [a.pop(f"layer{k}_W") for k in range(depth)]
        self.c = [a.pop(f"layer{k}_b") for k in range(depth)]
        self.C = a.pop("C", None)
        self.S = a.pop("S", None)
        self.C0 = a.pop("C0", None)
        self.W_out, self.h = a.pop("W_out"), a.pop("h")
        self.A, self.b, self.W1, self.b1 = a.pop("A"), a.pop("b"), a.pop("W1"), a.pop("b1")
        self.W2, self.b2 = a.pop("W2"), a.pop("b2")
        self.x, self.y_s, self.teach_target = a.pop("x"), a.pop("y_s"), a.pop("teach_target")
        self.eps_c, self.eps_a, self.gamma = a.pop("eps_c"), a.pop("eps_a"), a.pop("gamma")
        self.diag_tle, self.diag_pe, self.gain = a.pop("diag_tle"), a.pop("diag_pe"), a.pop("gain")
        if a:
            raise ValueError(f"DeepArrays: unknown arrays {sorted(a)}")

    def controller_params(self) -> list[Any]:
        """The controller's parameters in the order of :meth:`controller_descent`'s output."""
        head = [self.W_out, self.h] if self.C is None else [self.C, self.W_out, self.h]
        return head + [p for pair in zip(self.W, self.c, strict=True) for p in pair]


def _features(s: DeepArrays, x: Any, o: ArrayOps) -> list[Any]:
    """``[u_0 = x, u_1, ..., u_L]``, the hidden activities."""
    us = [x]
    for W, c in zip(s.W, s.c, strict=True):
        us.append(o.tanh(o.mv(W, us[-1]) + c))
    return us


def _preactivation(s: DeepArrays, us: list[Any], o: ArrayOps) -> Any:
    z = o.mv(s.W_out, us[-1]) + s.h
    return z if s.C is None else z + o.mv(s.C, us[0])


def mlp_act(s: DeepArrays, x: Any, *, ops: ArrayOps = TORCH) -> Any:
    """``y = K(x)``, the controller's output ``[B, m]``."""
    return ops.tanh(_preactivation(s, _features(s, x, ops), ops))


def _pullback(s: DeepArrays, us: list[Any], w: Any, o: ArrayOps) -> list[Any]:
    """``(∂z/∂θ)ᵀ w`` for every controller parameter (order of ``controller_params``); a weight
    matrix's is the rank-one pair ``(a, u)`` for ``a uᵀ``, formed by the update."""
    head = [(w, us[-1]), w] if s.C is None else [(w, us[0]), (w, us[-1]), w]
    ubar = o.mv(o.T(s.W_out), w)
    tail: list[Any] = []
    for k in range(len(s.W) - 1, -1, -1):
        abar = (1.0 - us[k + 1] * us[k + 1]) * ubar
        tail[:0] = [(abar, us[k]), abar]
        if k:
            ubar = o.mv(o.T(s.W[k]), abar)
    return head + tail


def _cat(a: Any, b: Any) -> Any:
    """``[a; b]`` along the last axis."""
    return np.concatenate((a, b), -1) if isinstance(a, np.ndarray) else torch.cat((a, b), -1)


def _outer2(a1: Any, b1: Any, a2: Any, b2: Any) -> Any:
    """``a1 b1ᵀ + a2 b2ᵀ`` as one product of rank two (one temporary instead of three)."""
    stack = np.stack if isinstance(a1, np.ndarray) else torch.stack
    return stack((a1, a2), -1) @ stack((b1, b2), -2)


def _clip_(t: Any, r: float) -> Any:
    """``clip_r`` of a fresh temporary, in place (no second large array)."""
    if isinstance(t, np.ndarray):
        np.maximum(t, -r, out=t)
        return np.minimum(t, r, out=t)
    return t.clamp_(-r, r)


def _gain(s: DeepArrays) -> Any:
    G = s.W_out
    for W in reversed(s.W):
        G = G @ W
    return G if s.C is None else G + s.C


def deep_sox_step(
    s: DeepArrays, x_next: Any, *, guide: Any | None, damping: float, ops: ArrayOps = TORCH
) -> None:
    """DeepSox's learning step (Sox's rule, docs/algorithm.md section 2), in place on ``s``.

    With ``x = s.x``, the motor values sent ``y_s = s.y_s`` and ``x' = x_next``: the model's
    descent of ``‖ξ‖²``, ``ξ = x' − ψ(y_s, x)`` (``clip_0.1``), the controller's descent of the
    time-loop error and, for the robots in ``guide`` (``[B]`` bools, or None), the guidance
    ``(∂z/∂θ)ᵀ P δ`` with ``P = J_yᵀ(LLᵀ)⁻¹J_y`` (J_y after the model step) and
    ``δ = (y^G − y_s) ⊙ g'``, both by :func:`~gso_torch.kernels.guided_update` (``clip_0.05``,
    the cubic damping of C toward ``C0``). Writes ``diag_tle``, ``diag_pe`` and ``gain``.
    """
    o = ops
    x, y_s = s.x, s.y_s
    m = y_s.shape[-1]
    W1 = s.W1  # [B, hidden, m + n], acting on [y; x]; whole (contiguous) in every product

    def hidden(y: Any) -> Any:  # the model's hidden layer q at (y, x)
        return o.tanh(o.mv(W1, _cat(y, x)) + s.b1)

    def psi(y: Any, q: Any) -> Any:
        out = o.mv(s.A, y) + s.b + o.mv(s.W2, q) + s.b2
        return out if s.S is None else out + o.mv(s.S, x)

    # the controller at x and the loop Jacobian L = J_y K' + J_x
    us = _features(s, x, o)
    y = o.tanh(_preactivation(s, us, o))
    gp = 1.0 - y * y
    G = (1.0 - us[1] * us[1])[..., None] * s.W[0]
    for k in range(1, len(s.W)):
        G = (1.0 - us[k + 1] * us[k + 1])[..., None] * (s.W[k] @ G)
    Kp = s.W_out @ G
    if s.C is not None:
        Kp = Kp + s.C
    Kp = gp[..., None] * Kp
    q = hidden(y)
    dq = 1.0 - q * q
    W2Q = s.W2 * dq[..., None, :]
    J = W2Q @ W1  # [J_y − A, J_x − S]
    Jx = J[..., m:]
    if s.S is not None:
        Jx = Jx + s.S
    L = (s.A + J[..., :m]) @ Kp + Jx

    q_s = hidden(y_s)
    xi = x_next - psi(y_s, q_s)
    Linv = o.inv(L, 1e-8)
    v = o.mv(Linv, xi)
    chi = o.mv(o.T(Linv), v)

    # the tangent of the loop along v ...
    dus, das = [v], []
    for W, u in zip(s.W, us[1:], strict=True):
        das.append(o.mv(W, dus[-1]))
        dus.append((1.0 - u * u) * das[-1])
    dz = o.mv(s.W_out, dus[-1])
    if s.C is not None:
        dz = dz + o.mv(s.C, v)
    dy = gp * dz
    dp = o.mv(W1, _cat(dy, v))
    # ... and the reverse pass of chi^T (L v): the descent -1/2 dE/dθ of every parameter
    dq_bar = o.mv(o.T(s.W2), chi)
    dp_bar = dq * dq_bar
    dy_bar = o.mv(o.T(s.A), chi) + o.mv(o.T(W1), dp_bar)[..., :m]
    y_bar = o.mv(o.T(W1), dq * (-2.0 * q * dp * dq_bar))[..., :m]
    dz_bar = gp * dy_bar
    z_bar = gp * (y_bar - 2.0 * y * dz * dy_bar)
    head = [_outer2(dz_bar, dus[-1], z_bar, us[-1]), z_bar]
    if s.C is not None:
        head.insert(0, _outer2(dz_bar, v, z_bar, x))
    du_bar = o.mv(o.T(s.W_out), dz_bar)
    u_bar = o.mv(o.T(s.W_out), z_bar)
    tail: list[Any] = []
    for k in range(len(s.W) - 1, -1, -1):
        u = us[k + 1]
        d = 1.0 - u * u
        da_bar = d * du_bar
        a_bar = d * (u_bar - 2.0 * u * das[k] * du_bar)
        tail[:0] = [_outer2(da_bar, dus[k], a_bar, us[k]), a_bar]
        if k:
            du_bar = o.mv(o.T(s.W[k]), da_bar)
            u_bar = o.mv(o.T(s.W[k]), a_bar)
    descents = head + tail

    # the model's descent of |xi|^2 at (y_s, x), Eq. 4
    e = (1.0 - q_s * q_s) * o.mv(o.T(s.W2), xi)
    steps = [(s.A, o.outer(xi, y_s)), (s.b, xi), (W1, o.outer(e, _cat(y_s, x))), (s.b1, e),
             (s.W2, o.outer(xi, q_s)), (s.b2, xi)]
    if s.S is not None:
        steps.append((s.S, o.outer(xi, x)))
    ea2, ea3 = s.eps_a[:, None], s.eps_a[:, None, None]
    for p, step in steps:  # every step from the model before it
        p += _clip_((ea3 if step.ndim == 3 else ea2) * step, 0.1)

    # the guidance: at the controller before its step, J_y after the model step
    guidances, gamma = None, 0.0
    if guide is not None:
        q2 = hidden(y)
        Jy = s.A + ((s.W2 * (1.0 - q2 * q2)[..., None, :]) @ W1)[..., :m]
        w = o.mv(sensor_space_metric(Jy, Linv, ops=o), (s.teach_target - y_s) * gp)
        guidances, gamma = _pullback(s, us, w, o), s.gamma * guide
    params = s.controller_params()
    k = len(params)
    targets = [s.C0] + [None] * (k - 1) if s.C is not None else [None] * k
    guided_update(params, descents, guidances, lr=s.eps_c, gamma=gamma, clips=[0.05] * k,
                  damping=[damping] * k, damping_targets=targets, ops=o)
    s.diag_tle[...] = (v * v).sum(-1)
    s.diag_pe[...] = (xi * xi).sum(-1)
    s.gain[...] = _gain(s)
