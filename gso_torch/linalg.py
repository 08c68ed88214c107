"""Batched linear algebra with the reference's regularised fallbacks (docs/algorithm.md section 0)."""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["pinv", "inv", "solve", "solve_pinv", "clip", "mv", "outer", "eye_like"]


def eye_like(M: Tensor, size: int | None = None) -> Tensor:
    """Identity of the trailing size of ``M`` (or ``size``), same dtype and device."""
    k = M.shape[-1] if size is None else size
    return torch.eye(k, dtype=M.dtype, device=M.device)


def inv(M: Tensor, lam: float = 1e-8) -> Tensor:
    """Inverse of a batch of square matrices ``[..., k, k]``.

    Only where the inverse is not finite (a singular or ill-posed matrix) is it recomputed as
    ``(M + lam I)^-1``, so a singular matrix never yields NaN. A matrix with a NaN or Inf entry
    gets an all-NaN inverse (not an error, and not a finite stand-in): a robot's non-finite
    state stays its own, for the runner's fault check to find.
    """
    Minv, info = torch.linalg.inv_ex(M)
    bad = (info != 0) | ~torch.isfinite(Minv).flatten(-2).all(-1)
    if bool(bad.any()):
        eye = eye_like(M)
        finite = torch.isfinite(M).flatten(-2).all(-1)[..., None, None]
        Mreg = torch.where(finite, torch.where(bad[..., None, None], M + lam * eye, M), eye)
        Minv, info = torch.linalg.inv_ex(Mreg)
        still = (info != 0) | ~torch.isfinite(Minv).flatten(-2).all(-1)
        if bool(still.any()):  # an ill-posed finite input: the regularised pinv
            Minv = torch.where(still[..., None, None], torch.linalg.pinv(Mreg), Minv)
            Minv = torch.nan_to_num(Minv, nan=0.0, posinf=0.0, neginf=0.0)
        Minv = torch.where(finite, Minv, torch.full_like(Minv, math.nan))
    return Minv


def pinv(M: Tensor, lam: float = 1e-8) -> Tensor:
    """Pseudo-inverse of ``[..., r, c]`` as the reference computes it (docs/algorithm.md section 0).

    ``(MᵀM)⁻¹Mᵀ`` if r > c, else ``Mᵀ(MMᵀ)⁻¹`` (the exact inverse for square invertible M). The
    Gram matrix's inverse falls back to ``(Gram + lam I)⁻¹`` only where it is not finite.
    """
    r, c = M.shape[-2], M.shape[-1]
    Mt = M.transpose(-1, -2)
    if r == c:
        return inv(M, lam)
    if r > c:
        return inv(Mt @ M, lam) @ Mt
    return Mt @ inv(M @ Mt, lam)


def clip(X: Tensor, r: float) -> Tensor:
    """``clip_r``: every element clipped to ``[-r, r]``."""
    return X.clamp(-r, r)


def mv(M: Tensor, v: Tensor) -> Tensor:
    """Batched matrix-vector product ``[..., r, c] x [..., c] -> [..., r]``."""
    return (M @ v.unsqueeze(-1)).squeeze(-1)


def outer(a: Tensor, b: Tensor) -> Tensor:
    """Batched outer product ``[..., r] x [..., c] -> [..., r, c]``."""
    return a.unsqueeze(-1) * b.unsqueeze(-2)


def solve(M: Tensor, b: Tensor, lam: float = 1e-8) -> Tensor:
    """``M⁻¹ b`` for square ``M: [..., k, k]``, ``b: [..., k]`` (the same fallback as :func:`inv`)."""
    out, info = torch.linalg.solve_ex(M, b.unsqueeze(-1))
    if bool(info.any()) or not bool(torch.isfinite(out).all()):
        return mv(inv(M, lam), b)
    return out.squeeze(-1)


def solve_pinv(M: Tensor, b: Tensor, lam: float = 1e-8) -> Tensor:
    """``pinv(M) b`` (docs/algorithm.md section 0), by a solve where M is square."""
    if M.shape[-1] == M.shape[-2]:
        return solve(M, b, lam)
    return mv(pinv(M, lam), b)
