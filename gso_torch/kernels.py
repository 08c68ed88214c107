"""The algorithm layer: every learning rule of guided homeokinesis once, over an array namespace.

Each function names the paper's equations (Martius & Herrmann 2011) and the section of
docs/algorithm.md it implements. The presets' learning steps are :func:`sox_step` and
:func:`semox_step`; both are composed of the closed forms below and end in the guided update of
Eq. 9, :func:`guided_update`, which :func:`gso_torch.optim.guided_step` and
:class:`gso_torch.GuidedHomeokinesis` apply as well.

Every function takes torch tensors (``ops=TORCH``, the default; any device) or numpy arrays
(``ops=NUMPY``; on CPU the presets pass numpy views that share memory with the modules' tensors,
so a step updates the parameters in place without copies). Numpy runs the same arithmetic with a
fraction of eager torch's per-operation overhead, which at the sizes of robot control
(n, m ≤ 64) is most of the cost. Tests hold the two namespaces equal to each other, the closed
forms equal to autograd's gradients of the losses in :mod:`gso_torch.losses`, and the presets
equal to the reference trajectories.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from . import linalg as _tl
from ._types import Array

__all__ = [
    "ArrayOps",
    "TORCH",
    "NUMPY",
    "ops_for",
    "linear_loop_jacobian",
    "tle_descent_closed_form",
    "motor_tle_descent_closed_form",
    "sensor_space_metric",
    "motor_space_gram",
    "motor_space_metric",
    "guided_update",
    "sox_model_step",
    "SoxArrays",
    "SemoxArrays",
    "sox_step",
    "semox_step",
]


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


def _np_T(M):
    return np.swapaxes(M, -1, -2)


def _np_clip(X, r):
    # np.clip's wrapper costs 3x; one temporary, not two (a fresh large array is page faults)
    out = np.maximum(X, -r)
    return np.minimum(out, r, out=out)


def _np_any(m) -> bool:
    return bool(np.any(m))


def _torch_T(M):
    return M.transpose(-1, -2)


def _torch_where(c, a, b):
    return torch.where(c, a, b)


def _torch_any(m) -> bool:
    return bool(m.any())


@dataclass(frozen=True)
class ArrayOps:
    """The array namespace a kernel computes with: numpy or torch, the same names and meaning.

    Module-level functions only (no lambdas), so that anything holding one pickles.
    """

    name: str
    mv: Callable
    outer: Callable
    solve: Callable
    solve_pinv: Callable
    inv: Callable
    T: Callable
    clip: Callable
    tanh: Callable
    sqrt: Callable
    where: Callable
    any: Callable

    def __reduce__(self):  # the two namespaces are singletons: unpickle to the same object
        return (_ops_named, (self.name,))


NUMPY = ArrayOps(
    name="numpy", mv=_np_mv, outer=_np_outer, solve=_np_solve, solve_pinv=_np_solve_pinv,
    inv=_np_inv, T=_np_T, clip=_np_clip, tanh=np.tanh, sqrt=np.sqrt, where=np.where, any=_np_any,
)

TORCH = ArrayOps(
    name="torch", mv=_tl.mv, outer=_tl.outer, solve=_tl.solve, solve_pinv=_tl.solve_pinv,
    inv=_tl.inv, T=_torch_T, clip=_tl.clip, tanh=torch.tanh, sqrt=torch.sqrt, where=_torch_where,
    any=_torch_any,
)


def _ops_named(name: str) -> ArrayOps:
    return NUMPY if name == "numpy" else TORCH


def ops_for(tensor: torch.Tensor, kernel: str) -> ArrayOps:
    """The namespace for ``kernel`` (``"auto"``, ``"numpy"``, ``"torch"``) and a tensor's device."""
    if kernel == "torch" or (kernel == "auto" and tensor.device.type != "cpu"):
        return TORCH
    if tensor.device.type != "cpu":
        raise ValueError(f"kernel='numpy' needs CPU tensors, got device {tensor.device}")
    return NUMPY


# --- closed forms of the time-loop error's descent (docs/algorithm.md sections 1 and 3) -----


def linear_loop_jacobian(C: Array, A: Array, S: Array | None, y: Array) -> Array:
    """``L = A G' C + S`` with ``G' = diag(1 − y²)`` (paper Eq. 7; docs/algorithm.md section 1).

    ``[B, n, n]`` for numpy or torch arrays; ``S = None`` for the model without ``S x``.
    """
    return _loop_jacobian(C, A, S, 1.0 - y * y)


def _loop_jacobian(C: Array, A: Array, S: Array | None, gp: Array) -> Array:
    L = A @ (gp[..., None] * C)
    return L if S is None else L + S


def tle_descent_closed_form(
    C: Array,
    h: Array,
    A: Array,
    S: Array | None,
    x: Array,
    xi: Array,
    *,
    lam: float = 1e-8,
    ops: ArrayOps = TORCH,
) -> dict[str, Array]:
    """``−½ ∂E_TLE/∂C`` and ``−½ ∂E_TLE/∂h`` of the sensor-space time-loop error (Eqs. 5–8).

    docs/algorithm.md section 1: with ``y = tanh(C x + h)``, ``L = A G' C + S``, ``v = L⁻¹ ξ``,
    ``χ = L⁻ᵀ v``, ``μ = G' Aᵀ χ`` and ``ζ = C v``::

        dC = μ vᵀ − 2 (μ ⊙ y ⊙ ζ) xᵀ,    dh = −2 μ ⊙ y ⊙ ζ

    which is ``−½`` autograd's gradient of :func:`gso_torch.losses.time_loop_error` (tested).

    Args:
        C, h: the controller, ``[B, m, n]`` and ``[B, m]``.
        A, S: the model's ``[B, n, m]`` and ``[B, n, n]`` (S None: no ``S x`` term).
        x: the sensors the prediction was made from, ``[B, n]``.
        xi: the prediction error ``ξ``, ``[B, n]``.
        lam: regulariser of ``L⁻¹``, used only where L is singular.
        ops: :data:`TORCH` or :data:`NUMPY`, the kind of the arrays.

    Returns:
        ``dC, dh`` and the intermediates ``y, gp`` (g'), ``L, Linv, v, chi, mu, zeta``.
    """
    o = ops
    y = o.tanh(o.mv(C, x) + h)
    gp = 1.0 - y * y
    L = _loop_jacobian(C, A, S, gp)
    Linv = o.inv(L, lam)
    v = o.mv(Linv, xi)
    chi = o.mv(o.T(Linv), v)
    mu = gp * o.mv(o.T(A), chi)
    zeta = o.mv(C, v)
    myz = mu * y * zeta
    dC = o.outer(mu, v) - 2.0 * o.outer(myz, x)
    return dict(dC=dC, dh=-2.0 * myz, y=y, gp=gp, L=L, Linv=Linv, v=v, chi=chi, mu=mu, zeta=zeta)


def motor_tle_descent_closed_form(
    C: Array,
    h: Array,
    A: Array,
    x: Array,
    xi: Array,
    *,
    reg_eye: Array | None = None,
    clipped: bool = True,
    ops: ArrayOps = TORCH,
) -> dict[str, Array]:
    """SeMoX's controller direction, the motor-space time-loop error's descent (§3 of docs/algorithm.md).

    With ``η = tanh(pinv(A) ξ)``, ``Z = clip_3(C x + h) + clip_1(η)``, ``g' = 1 − tanh²(Z)``,
    ``ζ = η / g'``, ``R = C A``, ``χ = (R Rᵀ + λ I)⁻¹ ζ``, ``v = clip_3(Rᵀ χ)`` and
    ``ρ = 2 tanh(Z) ⊙ χ ⊙ ζ``::

        dC = χ (A v)ᵀ − ρ xᵀ,    dh = −ρ

    before ε and the root-error factor. With ``reg_eye = None`` (λ = 0) and ``clipped = False``
    this is exactly ``−½ ∂/∂(C, h)`` of :func:`gso_torch.losses.motor_time_loop_error`, Eqs. 7–8
    in motor space (tested); the reference runs with ``λ = 0.001`` and the clips.

    Args:
        C, h: the controller, ``[B, m, n]`` and ``[B, m]``.
        A: the model's motor response, ``[B, n, m]``.
        x: the sensors of the previous step, ``[B, n]``.
        xi: the prediction error ``ξ``, ``[B, n]``.
        reg_eye: ``λ I`` (``[m, m]``) added to ``R Rᵀ``, or None for λ = 0.
        clipped: apply the reference's clips ``clip_3(z)``, ``clip_1(η)`` and ``clip_3(v)``.
        ops: :data:`TORCH` or :data:`NUMPY`, the kind of the arrays.

    Returns:
        ``dC, dh`` and the intermediates ``eta, Z, gp`` (g'), ``R, chi, v, rho``.
    """
    o = ops
    eta = o.tanh(o.solve_pinv(A, xi, 1e-3))
    z = o.mv(C, x) + h
    Z = (o.clip(z, 3.0) + o.clip(eta, 1.0)) if clipped else (z + eta)
    tZ = o.tanh(Z)
    gp = 1.0 - tZ * tZ
    zeta = eta / gp
    R = C @ A
    Rt = o.T(R)
    RRt = R @ Rt
    chi = o.solve(RRt if reg_eye is None else RRt + reg_eye, zeta)
    v = o.mv(Rt, chi)
    if clipped:
        v = o.clip(v, 3.0)
    rho = 2.0 * tZ * chi * zeta
    dC = o.outer(chi, o.mv(A, v)) - o.outer(rho, x)
    return dict(dC=dC, dh=-rho, eta=eta, Z=Z, gp=gp, R=R, chi=chi, v=v, rho=rho)


# --- the metrics: Eq. 9's (LLᵀ)⁻¹ preconditioning in motor space ----------------------------


def sensor_space_metric(A: Array, Linv: Array, *, ops: ArrayOps = TORCH) -> Array:
    """Sox's metric ``P = Aᵀ pinv(L)ᵀ pinv(L) A`` (``= Aᵀ(LLᵀ)⁻¹A``), ``[B, m, m]``.

    The ``(LLᵀ)⁻¹`` of Eq. 9 carried into motor space through the model (docs/algorithm.md
    section 2). ``A`` may be any motor Jacobian ``∂M/∂y`` ``[B, n, m]``.
    """
    LA = Linv @ A
    return ops.T(LA) @ LA


def motor_space_gram(Lm: Array, reg_eye: Array, *, ops: ArrayOps = TORCH) -> Array:
    """``Lm Lmᵀ + λ I``, the inverse of SeMoX's metric, with ``Lm = G' C A`` (docs/algorithm.md §3).

    SeMoX's step solves with it (``P δ = solve(Lm Lmᵀ + λ I, δ)``); :func:`motor_space_metric`
    inverts it.
    """
    return Lm @ ops.T(Lm) + reg_eye


def motor_space_metric(Lm: Array, reg: float = 1e-3, *, ops: ArrayOps = TORCH) -> Array:
    """SeMoX's metric ``P = (Lm Lmᵀ + reg I)⁻¹``, ``[B, m, m]`` (Eq. 9 in motor space)."""
    k = Lm.shape[-1]
    eye = np.eye(k) if ops is NUMPY else torch.eye(k, dtype=Lm.dtype, device=Lm.device)
    return ops.inv(motor_space_gram(Lm, reg * eye, ops=ops))


# --- Eq. 9: the guided update ----------------------------------------------------------------


def _rows(value: float | Array, ndim: int) -> float | Array:
    """A float, or a per-robot ``[B]`` value shaped to broadcast against a ``[B, ...]`` parameter."""
    if isinstance(value, (int, float)):
        return value
    return value[_ROW_INDEX[ndim]] if ndim < 4 else value.reshape(value.shape + (1,) * (ndim - 1))


_ROW_INDEX = {1: (slice(None),), 2: (slice(None), None), 3: (slice(None), None, None)}


def _times(factor: float | Array, value: float | Array, ndim: int) -> float | Array:
    """``factor · value`` with a float or per-robot ``[B]`` factor; a factor of 1.0 is skipped."""
    if isinstance(factor, (int, float)):
        return value if factor == 1.0 else factor * value
    return _rows(factor, ndim) * value


def guided_update(
    params: Sequence[Array],
    descents: Sequence[Array | None],
    guidances: Sequence[Array | tuple[Array, Array] | None] | None,
    *,
    lr: float | Array,
    gamma: float | Array,
    clips: Sequence[float],
    scale: float | Array = 1.0,
    joint_clip: bool = False,
    damping: Sequence[float] | None = None,
    damping_targets: Sequence[Array | None] | None = None,
    ops: ArrayOps = TORCH,
) -> None:
    """The guided homeokinetic update, paper Eq. 9, in place on ``params``.

    The paper's ``(1/ε) ΔC = −∂E_TLE/∂C − γ ∂E_G/∂C (LLᵀ)⁻¹`` with the presets' conventions
    (docs/algorithm.md sections 1–3): both steps run along ``−½ ×`` gradient, the TLE step may be
    scaled (SeMoX's root-error factor f) and every step is clipped per element. For each
    parameter p (leading dimension B, one robot per row), with the descent direction
    ``d = −½ ∂E_TLE/∂p`` and the preconditioned guidance direction ``g = P (−½ ∂E_G/∂p)``::

        s = ε f d,    u = γ ε g
        joint_clip (SeMoX):   p += clip_r(s + u)
        otherwise (Sox):      p += clip_r(s);  p += clip_r(κ (p₀ − p)^{∘3});  p += clip_r(u)

    With γ = 0 (or no guidance) this is the unguided rule, Eq. 8.

    Args:
        params: the parameters, e.g. ``[C, h]`` with shapes ``[B, m, n]`` and ``[B, m]``.
        descents: ``d`` per parameter (None: no TLE step for it).
        guidances: ``g`` per parameter (None: no guidance for it), or None for no guidance. A
            pair ``(u, w)`` stands for the rank-one ``g = u wᵀ`` (the controller's
            ``P (−½ ∂E_G/∂C) = (P δ) xᵀ``), formed after the factor ``γ ε`` scales u.
        lr: ε, a float or ``[B]``.
        gamma: γ, a float or ``[B]`` (0 for robots whose guidance does not apply now).
        clips: the bound r of ``clip_r`` per parameter.
        scale: f, the factor on the TLE step only, a float or ``[B]``.
        joint_clip: clip the sum of both steps once (SeMoX) instead of each step (Sox).
        damping: κ per parameter, the cubic pull toward ``damping_targets`` (Sox only).
        damping_targets: p₀ per parameter (None: no damping for it).
        ops: :data:`TORCH` or :data:`NUMPY`, the kind of the arrays.
    """
    o = ops
    for i, p in enumerate(params):
        nd = p.ndim
        eps = _rows(lr, nd)
        d = descents[i]
        step = None if d is None else _times(scale, eps, nd) * d
        g = None if guidances is None else guidances[i]
        if g is None:
            g_step = None
        elif isinstance(g, tuple):  # rank one: the factor scales u before the outer product
            u, w = g
            g_step = o.outer(_times(gamma, _rows(lr, u.ndim), u.ndim) * u, w)
        else:
            g_step = _times(gamma, eps, nd) * g
        r = clips[i]
        if joint_clip:
            total = step if g_step is None else (g_step if step is None else step + g_step)
            if total is not None:
                p += o.clip(total, r)
            continue
        if step is not None:
            p += o.clip(step, r)
        target = None if damping_targets is None else damping_targets[i]
        if damping is not None and damping[i] and target is not None:
            p += o.clip(damping[i] * (target - p) ** 3, r)
        if g_step is not None:
            p += o.clip(g_step, r)


# --- the presets' learning steps -------------------------------------------------------------


def sox_model_step(
    A: Array,
    S: Array | None,
    b: Array,
    x: Array,
    xi: Array,
    y_hat: Array,
    *,
    eps_a: Array,
    damping: float,
    A0: Array,
    ops: ArrayOps = TORCH,
) -> None:
    """Sox's model step, Eq. 4 with the reference's clips and damping (docs/algorithm.md §2).

    In place: ``A += clip_0.1(ε_A ξ ŷᵀ)``, ``A += clip_0.1(d (A₀ − A)^{∘3})``,
    ``S += clip_0.1(ε_A ξ xᵀ − 10 d S)`` (if S is not None), ``b += clip_0.1(ε_A ξ − d b)``.

    Args:
        A, S, b: the model's parameters (S None: no ``S x`` term).
        x: the sensors the prediction was made from; xi: its error ξ; y_hat: ŷ, ``[B, ·]``.
        eps_a: ε_A, ``[B]``.
        damping: d.
        A0: the damping target of A.
        ops: :data:`TORCH` or :data:`NUMPY`, the kind of the arrays.
    """
    o = ops
    ea = eps_a[:, None]
    A += o.clip(ea[..., None] * o.outer(xi, y_hat), 0.1)
    A += o.clip(damping * (A0 - A) ** 3, 0.1)
    if S is not None:
        S += o.clip(ea[..., None] * o.outer(xi, x) - 10.0 * damping * S, 0.1)
    b += o.clip(ea * xi - damping * b, 0.1)


@dataclass(frozen=True, slots=True)
class SoxArrays:
    """The arrays Sox's learning step reads and updates in place (docs/algorithm.md §2).

    Parameters ``C [B, m, n]``, ``h [B, m]``, ``A [B, n, m]``, ``S [B, n, n]``, ``b [B, n]``; the
    history ``x`` (the sensors the prediction was made from) and ``y_s`` (the motor values sent);
    the per-robot ``eps_c, eps_a, gamma`` ``[B]``; the damping targets ``C0, A0``; the teaching
    target ``[B, m]`` and ``teach_pending [B]`` (updated); the outputs ``diag_tle, diag_pe`` ``[B]``. All of one kind (numpy or
    torch), as the ``ops`` the step runs with.
    """

    C: Array
    h: Array
    A: Array
    S: Array
    b: Array
    x: Array
    y_s: Array
    eps_c: Array
    eps_a: Array
    gamma: Array
    C0: Array
    A0: Array
    teach_target: Array
    teach_pending: Array
    diag_tle: Array
    diag_pe: Array


@dataclass(frozen=True, slots=True)
class SemoxArrays:
    """The arrays SeMoX's learning step reads and updates in place (docs/algorithm.md §3).

    Parameters ``C [B, m, n]``, ``h [B, m]`` (the reference's H), ``A [B, n, m]``, ``b [B, n]``
    (the reference's B); the history ``x`` and ``y_prev``; the running mean of the prediction
    error ``error_mean`` and the per-robot ``eps_c, eps_a, gamma_cont, gamma_teach`` ``[B]``; the
    teaching target ``[B, m]`` and ``teach_pending [B]`` (updated); ``reg_eye`` (0.001 I); the
    outputs ``diag_tle, diag_pe`` ``[B]``.
    """

    C: Array
    h: Array
    A: Array
    b: Array
    x: Array
    y_prev: Array
    error_mean: Array
    eps_c: Array
    eps_a: Array
    gamma_cont: Array
    gamma_teach: Array
    teach_target: Array
    teach_pending: Array
    reg_eye: Array
    diag_tle: Array
    diag_pe: Array


def sox_step(
    s: SoxArrays,
    x_next: Array,
    *,
    teaching: bool,
    damping: float,
    causeaware: float,
    extended: bool = True,
    ops: ArrayOps = TORCH,
) -> None:
    """Sox's learning step (docs/algorithm.md section 2), in place on the arrays of ``s``.

    The model step (Eq. 4, :func:`sox_model_step`), the controller's descent of the sensor-space
    time-loop error (Eqs. 5–8, :func:`tle_descent_closed_form`) and, for the robots with a
    pending teaching target and γ > 0 (the teaching variant; the target is then consumed), the guidance of Eqs. 9–10 with
    ``δ = (y^G − y_s) ⊙ g'`` (``= −½ ∂E_G/∂h``) and :func:`sensor_space_metric` from the updated
    A, all applied by :func:`guided_update`.

    Args:
        s: the state (:class:`SoxArrays`).
        x_next: the sensors ``x'`` the prediction is checked against, ``[B, n]``.
        teaching: the teaching variant (else pending targets are ignored).
        damping: d; causeaware: c_a; extended: the model's ``S x`` term (else S is unused).
        ops: :data:`TORCH` or :data:`NUMPY`, the kind of the arrays.
    """
    o = ops
    C, h, A, b = s.C, s.h, s.A, s.b
    S = s.S if extended else None
    x, y_s = s.x, s.y_s
    pred = o.mv(A, y_s) + b
    if S is not None:
        pred = pred + o.mv(S, x)
    xi = x_next - pred
    d = tle_descent_closed_form(C, h, A, S, x, xi, ops=o)
    y_hat = d["y"] + causeaware * o.solve_pinv(A, xi) if causeaware else d["y"]
    sox_model_step(A, S, b, x, xi, y_hat, eps_a=s.eps_a, damping=damping, A0=s.A0, ops=o)
    guidance, gamma = None, 0.0
    guide = (s.teach_pending & (s.gamma > 0)) if teaching else None
    if guide is not None and o.any(guide):
        p_delta = o.mv(sensor_space_metric(A, d["Linv"], ops=o), (s.teach_target - y_s) * d["gp"])
        guidance, gamma = ((p_delta, x), p_delta), s.gamma * guide
        pending = s.teach_pending
        pending &= ~guide
    guided_update(
        (C, h), (d["dC"], d["dh"]), guidance, lr=s.eps_c, gamma=gamma, clips=(0.05, 0.05),
        damping=(damping, 0.0), damping_targets=(s.C0, None), ops=o,
    )
    v = d["v"]
    s.diag_tle[...] = (v * v).sum(-1)
    s.diag_pe[...] = (xi * xi).sum(-1)


def semox_step(
    s: SemoxArrays, x_now: Array, y_now: Array, *, root_error: int, ops: ArrayOps = TORCH
) -> None:
    """SeMoX's learning step (docs/algorithm.md section 3), in place on the arrays of ``s``.

    The prediction error and its running mean (pain skips the model step), the controller's
    descent of the motor-space time-loop error (:func:`motor_tle_descent_closed_form`) scaled by
    the root-error factor ``f = 0.1 / √(vᵀv + 1e-6)``, and the guidance of Eqs. 9–10 in motor
    space, ``P δ = (Lm Lmᵀ + 0.001 I)⁻¹ δ`` (:func:`motor_space_gram`) with the continuity term
    ``γ_cont (y_{t−1} − y_t) ⊙ g'`` and, for robots with a pending target (the cross-motor
    coupling variant, Eqs. 11–13), ``γ_teach (y^G − y_{t−1}) ⊙ g'``; both applied by
    :func:`guided_update` with a joint clip. Then the model step (Eq. 4 with the reference's
    factor ``f_A`` and clips), which uses A from before it (the controller step read it first).

    Args:
        s: the state (:class:`SemoxArrays`).
        x_now: the sensors of this step ``x_t``; y_now: the motor values ``y_t`` just computed.
        root_error: bit 1 scales the controller step by f, bit 2 the model step by f_A.
        ops: :data:`TORCH` or :data:`NUMPY`, the kind of the arrays.
    """
    o = ops
    C, h, A, b = s.C, s.h, s.A, s.b
    x, y_prev = s.x, s.y_prev
    xi = x_now - (o.mv(A, y_prev) + b)
    e = abs(xi).sum(-1) / xi.shape[-1]  # the mean, without numpy's wrapper of it
    error_mean = s.error_mean
    error_mean *= 0.999
    error_mean += 0.001 * e
    pain = e > 5.0 * error_mean

    d = motor_tle_descent_closed_form(C, h, A, x, xi, reg_eye=s.reg_eye, ops=o)
    gp = d["gp"]
    delta = s.gamma_cont[:, None] * ((y_prev - y_now) * gp)
    teach = s.teach_pending & (s.gamma_teach != 0)
    if o.any(teach):
        d_teach = s.gamma_teach[:, None] * ((s.teach_target - y_prev) * gp)
        delta = delta + o.where(teach[:, None], d_teach, 0.0 * d_teach)
        pending = s.teach_pending
        pending &= ~teach
    p_delta = o.solve(motor_space_gram(gp[..., None] * d["R"], s.reg_eye, ops=o), delta)
    v = d["v"]
    vv = (v * v).sum(-1)
    f = 0.1 / o.sqrt(vv + 1e-6) if root_error & 1 else 1.0
    # the γs are inside δ, and the guidance is not scaled by f
    guided_update(
        (C, h), (d["dC"], d["dh"]), ((p_delta, x), p_delta), lr=s.eps_c, gamma=1.0,
        clips=(0.01, 0.1), scale=f, joint_clip=True, ops=o,
    )
    # model, unless pain
    if root_error & 2:
        step_a = (s.eps_a * (0.1 / o.sqrt((xi * xi).sum(-1) + 1e-6)))[:, None]
    else:
        step_a = s.eps_a[:, None] + 0.0 * xi[:, :1]
    step_a = o.where(pain[:, None], 0.0 * step_a, step_a)
    A += o.clip(step_a[..., None] * o.outer(xi, y_prev), 0.01)
    b += o.clip(0.2 * step_a * xi, 0.01)
    s.diag_tle[...] = vv
    s.diag_pe[...] = (xi * xi).sum(-1)
