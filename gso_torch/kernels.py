"""The closed-form learning steps of Sox and SeMoX, written once over an array namespace.

The presets' hot path. Each kernel takes an ``ops`` namespace — :data:`TORCH` (any device) or
:data:`NUMPY` (CPU: numpy views that share memory with the modules' tensors, so a step updates
the parameters in place without copies) — and updates the parameters in place. Numpy runs the
same arithmetic with a fraction of eager torch's per-operation overhead, which at the sizes of
robot control (n, m ≤ 64) is most of the cost. Tests hold both namespaces equal to each other,
to the autograd losses with the guidance optimizer, and to the reference trajectories.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import torch

from . import linalg as _tl

__all__ = ["TORCH", "NUMPY", "semox_learn", "sox_learn", "ops_for"]


def _np_mv(M, v):
    return np.matmul(M, v[..., None])[..., 0]


def _np_outer(a, b):
    return a[..., :, None] * b[..., None, :]


def _np_solve(M, b, lam=1e-8):
    try:
        out = np.linalg.solve(M, b[..., None])[..., 0]
        if np.isfinite(out).all():
            return out
    except np.linalg.LinAlgError:
        pass
    return _tl.solve(torch.from_numpy(M), torch.from_numpy(b), lam).numpy()


def _np_inv(M, lam=1e-8):
    try:
        out = np.linalg.inv(M)
        if np.isfinite(out).all():
            return out
    except np.linalg.LinAlgError:
        pass
    return _tl.inv(torch.from_numpy(M), lam).numpy()


def _np_solve_pinv(M, b, lam=1e-8):
    if M.shape[-1] == M.shape[-2]:
        return _np_solve(M, b, lam)
    return _np_mv(_tl.pinv(torch.from_numpy(M), lam).numpy(), b)


NUMPY = SimpleNamespace(
    name="numpy",
    mv=_np_mv,
    outer=_np_outer,
    solve=_np_solve,
    solve_pinv=_np_solve_pinv,
    inv=_np_inv,
    T=lambda M: np.swapaxes(M, -1, -2),
    clip=lambda X, r: np.minimum(np.maximum(X, -r), r),  # np.clip's wrapper costs 3x
    tanh=np.tanh,
    sqrt=np.sqrt,
    where=np.where,
    any=lambda m: bool(np.any(m)),
)

TORCH = SimpleNamespace(
    name="torch",
    mv=_tl.mv,
    outer=_tl.outer,
    solve=_tl.solve,
    solve_pinv=_tl.solve_pinv,
    inv=_tl.inv,
    T=lambda M: M.transpose(-1, -2),
    clip=_tl.clip,
    tanh=torch.tanh,
    sqrt=torch.sqrt,
    where=lambda c, a, b: torch.where(c, a, b),
    any=lambda m: bool(m.any()),
)


def ops_for(tensor: torch.Tensor, kernel: str) -> SimpleNamespace:
    """The namespace for ``kernel`` (``"auto"``, ``"numpy"``, ``"torch"``) and a tensor's device."""
    if kernel == "torch" or (kernel == "auto" and tensor.device.type != "cpu"):
        return TORCH
    if tensor.device.type != "cpu":
        raise ValueError(f"kernel='numpy' needs CPU tensors, got device {tensor.device}")
    return NUMPY


def semox_learn(o, s) -> None:
    """SeMoX's learning step (ALGORITHM.md section 3) in place on the arrays of ``s``.

    ``s`` holds ``C, H, A, B`` (parameters), ``x, y_prev, x_now, y_now`` (history),
    ``error_mean, eps_c, eps_a, gamma_cont, gamma_teach`` (``[B]``), ``teach_target`` and
    ``teach_pending`` (updated), ``reg_eye`` (0.001 I), ``root_error`` and the outputs
    ``diag_tle, diag_pe``.
    """
    C, H, A, B = s.C, s.H, s.A, s.B
    x, y_prev, x_now, y_now = s.x, s.y_prev, s.x_now, s.y_now
    xi = x_now - (o.mv(A, y_prev) + B)
    e = abs(xi).mean(-1)
    s.error_mean *= 0.999
    s.error_mean += 0.001 * e
    pain = e > 5.0 * s.error_mean

    eta = o.tanh(o.solve_pinv(A, xi, 1e-3))
    tZ = o.tanh(o.clip(o.mv(C, x) + H, 3.0) + o.clip(eta, 1.0))
    gp = 1.0 - tZ * tZ
    zeta = eta / gp
    R = C @ A
    Rt = o.T(R)
    chi = o.solve(R @ Rt + s.reg_eye, zeta)
    v = o.clip(o.mv(Rt, chi), 3.0)
    rho = 2.0 * tZ * chi * zeta
    vv = (v * v).sum(-1)
    # Guidance (Eq. 9) in motor space: P δ = (Lm Lmᵀ + 0.001 I)⁻¹ δ with Lm = G' R; the
    # continuity and teaching terms are summed.
    delta = s.gamma_cont[:, None] * ((y_prev - y_now) * gp)
    teach = s.teach_pending & (s.gamma_teach != 0)
    if o.any(teach):
        d_teach = s.gamma_teach[:, None] * ((s.teach_target - y_prev) * gp)
        delta = delta + o.where(teach[:, None], d_teach, 0.0 * d_teach)
        s.teach_pending &= ~teach
    Lm = gp[..., None] * R
    p_delta = o.solve(Lm @ o.T(Lm) + s.reg_eye, delta)
    eps_c = s.eps_c[:, None]
    f = (0.1 / o.sqrt(vv + 1e-6))[:, None] if s.root_error & 1 else 1.0
    # C += clip_0.01(f ΔC + ΔC_g), H += clip_0.1(f ΔH + ΔH_g); guidance is not scaled by f
    step_c = (eps_c * f)[..., None] * (o.outer(chi, o.mv(A, v)) - o.outer(rho, x))
    C += o.clip(step_c + o.outer(eps_c * p_delta, x), 0.01)
    H += o.clip((eps_c * f) * -rho + eps_c * p_delta, 0.1)
    # model, unless pain; it uses A from before (the controller step above read it first)
    if s.root_error & 2:
        step_a = (s.eps_a * (0.1 / o.sqrt((xi * xi).sum(-1) + 1e-6)))[:, None]
    else:
        step_a = s.eps_a[:, None] + 0.0 * xi[:, :1]
    step_a = o.where(pain[:, None], 0.0 * step_a, step_a)
    A += o.clip(step_a[..., None] * o.outer(xi, y_prev), 0.01)
    B += o.clip(0.2 * step_a * xi, 0.01)
    s.diag_tle[...] = vv
    s.diag_pe[...] = (xi * xi).sum(-1)


def sox_learn(o, s) -> None:
    """Sox's learning step (ALGORITHM.md section 2) in place on the arrays of ``s``.

    ``s`` holds ``C, h, A, S (or None), b``, ``x, y_s, x_next``, ``eps_c, eps_a, gamma``
    (``[B]``), ``damping, causeaware, C0, A0``, ``guide`` (``[B]`` bools: robots whose pending
    target applies now, or None), ``teach_target``, and the outputs ``diag_tle, diag_pe``.
    """
    C, h, A, S, b = s.C, s.h, s.A, s.S, s.b
    x, y_s, x_next = s.x, s.y_s, s.x_next
    pred = o.mv(A, y_s) + b
    if S is not None:
        pred = pred + o.mv(S, x)
    xi = x_next - pred
    y = o.tanh(o.mv(C, x) + h)
    gp = 1.0 - y * y
    L = A @ (gp[..., None] * C)
    if S is not None:
        L = L + S
    Linv = o.inv(L)
    v = o.mv(Linv, xi)
    chi = o.mv(o.T(Linv), v)
    mu = gp * o.mv(o.T(A), chi)
    zeta = o.mv(C, v)
    y_hat = y + s.causeaware * o.solve_pinv(A, xi)
    d = s.damping
    eps_a = s.eps_a[:, None]
    # model
    A += o.clip(eps_a[..., None] * o.outer(xi, y_hat), 0.1)
    A += o.clip(d * (s.A0 - A) ** 3, 0.1)
    if S is not None:
        S += o.clip(eps_a[..., None] * o.outer(xi, x) - 10.0 * d * S, 0.1)
    b += o.clip(eps_a * xi - d * b, 0.1)
    # controller (Eq. 8), with μ, v, ζ, y from before the model step
    eps_c = s.eps_c[:, None]
    myz = mu * y * zeta
    C += o.clip(eps_c[..., None] * (o.outer(mu, v) - 2.0 * o.outer(myz, x)), 0.05)
    C += o.clip(d * (s.C0 - C) ** 3, 0.05)
    h += o.clip(eps_c * (-2.0 * myz), 0.05)
    # guidance (Eq. 9): P = Aᵀ pinv(L)ᵀ pinv(L) A with the updated A
    if s.guide is not None:
        LA = Linv @ A
        p_delta = o.mv(o.T(LA) @ LA, (s.teach_target - y_s) * gp)
        g = (s.gamma * s.guide)[:, None] * eps_c
        C += o.clip(o.outer(g * p_delta, x), 0.05)
        h += o.clip(g * p_delta, 0.05)
    s.diag_tle[...] = (v * v).sum(-1)
    s.diag_pe[...] = (xi * xi).sum(-1)
