"""Guidance as an optimizer step (paper Eq. 9).

The homeokinetic step descends the time-loop error; guidance adds γ times the problem-specific
gradient, preconditioned by the metric that the time loop induces:

.. math::

    ΔC = −ε\\,\\frac{1}{2}\\frac{∂E_{TLE}}{∂C} − γ\\,ε\\,P\\,\\frac{1}{2}\\frac{∂E_G}{∂C},
    \\qquad P = (LLᵀ)^{-1} \\text{ carried into motor space}

Both presets step along ``−½ × gradient``, so their ε is twice a textbook step size; this module
makes that convention explicit (``HALF_GRADIENT``). With γ = 0 the step is exactly the unguided
rule (Eq. 8).

Two metric variants (ALGORITHM.md):

- :func:`sensor_space_metric` (Sox): ``P = Aᵀ pinv(L)ᵀ pinv(L) A`` (= ``Aᵀ(LLᵀ)⁻¹A``).
- :func:`motor_space_metric` (SeMoX): ``P = (Lm Lmᵀ + λ I)⁻¹`` with ``Lm = G' C A``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import torch
from torch import Tensor
from torch.optim import Optimizer

from .linalg import clip as clip_
from .linalg import inv

__all__ = [
    "HALF_GRADIENT",
    "GuidedHomeokinesis",
    "guided_step",
    "sensor_space_metric",
    "motor_space_metric",
]

#: The presets step along −½ × gradient: ``Δp = lr · HALF_GRADIENT · ∂E/∂p``.
HALF_GRADIENT = -0.5


def sensor_space_metric(A: Tensor, Linv: Tensor) -> Tensor:
    """Sox's metric ``P = Aᵀ pinv(L)ᵀ pinv(L) A``, ``[B, m, m]``."""
    LA = Linv @ A
    return LA.transpose(-1, -2) @ LA


def motor_space_metric(Lm: Tensor, reg: float = 1e-3) -> Tensor:
    """SeMoX's metric ``P = (Lm Lmᵀ + reg I)⁻¹``, ``[B, m, m]``."""
    eye = torch.eye(Lm.shape[-1], dtype=Lm.dtype, device=Lm.device)
    return inv(Lm @ Lm.transpose(-1, -2) + reg * eye)


def _per_robot(value: float | Tensor, like: Tensor) -> float | Tensor:
    """Broadcast a ``[B]`` tensor against a parameter ``[B, ...]``; floats pass through."""
    if isinstance(value, Tensor):
        return value.reshape(value.shape + (1,) * (like.dim() - 1))
    return value


def guided_step(
    params: Sequence[Tensor],
    tle_grads: Sequence[Tensor | None],
    guidance_grads: Sequence[Tensor | None] | None,
    *,
    lr: float | Tensor,
    gamma: float | Tensor,
    clips: Sequence[float],
    metric: Tensor | None = None,
    scale: float | Tensor = 1.0,
    joint_clip: bool = False,
    damping: Sequence[float] | None = None,
    damping_targets: Sequence[Tensor | None] | None = None,
    guidance_mask: Tensor | None = None,
) -> None:
    """The guided homeokinetic update (paper Eq. 9), in place, one call per learning step.

    For each parameter p (leading dimension B, one robot per row):

    - TLE step ``s = lr · scale · (−½ ∂E_TLE/∂p)``
    - guidance step ``g = γ · lr · P (−½ ∂E_G/∂p)`` (P acts on the motor index, p's dim 1)
    - ``joint_clip`` (SeMoX): ``p += clip(s + g)``;
      otherwise (Sox): ``p += clip(s)``, ``p += clip(d (p₀ − p)^{∘3})``, ``p += clip(g)``.

    Args:
        params: parameters, e.g. ``[C, h]`` with shapes ``[B, m, n]`` and ``[B, m]``.
        tle_grads: ``∂E_TLE/∂p`` per parameter (None: no TLE step for it).
        guidance_grads: ``∂E_G/∂p`` per parameter, or None for no guidance this step.
        lr: ε, a float or ``[B]``.
        gamma: γ, a float or ``[B]``. γ = 0 gives exactly the unguided rule.
        clips: per-element step bound r of ``clip_r`` for each parameter.
        metric: the preconditioner P ``[B, m, m]``; None means the identity.
        scale: factor on the TLE step only (SeMoX's root-error factor f), float or ``[B]``.
        joint_clip: clip the sum of both steps once (SeMoX) instead of each step (Sox).
        damping: per parameter d of the cubic pull ``d (p₀ − p)^{∘3}`` toward ``damping_targets``.
        damping_targets: p₀ per parameter (None: no damping for it).
        guidance_mask: ``[B]`` bools, robots whose guidance applies this step.
    """
    n = len(params)
    damping = damping if damping is not None else [0.0] * n
    damping_targets = damping_targets if damping_targets is not None else [None] * n
    for i, p in enumerate(params):
        g_tle = tle_grads[i]
        step = None
        if g_tle is not None:
            step = (_per_robot(lr, p) * _per_robot(scale, p)) * (HALF_GRADIENT * g_tle)
        g_step = None
        if guidance_grads is not None and guidance_grads[i] is not None:
            gg = HALF_GRADIENT * guidance_grads[i]
            if metric is not None:
                gg = metric @ gg if gg.dim() == 3 else (metric @ gg.unsqueeze(-1)).squeeze(-1)
            g_step = (_per_robot(gamma, p) * _per_robot(lr, p)) * gg
            if guidance_mask is not None:
                g_step = torch.where(_per_robot(guidance_mask, p), g_step, torch.zeros_like(g_step))
        if joint_clip:
            total = step if g_step is None else (g_step if step is None else step + g_step)
            if total is not None:
                p.add_(clip_(total, clips[i]))
            continue
        if step is not None:
            p.add_(clip_(step, clips[i]))
        target = damping_targets[i]
        if damping[i] and target is not None:
            p.add_(clip_(damping[i] * (target - p) ** 3, clips[i]))
        if g_step is not None:
            p.add_(clip_(g_step, clips[i]))


class GuidedHomeokinesis(Optimizer):
    r"""Guided homeokinesis (paper Eq. 9) as a ``torch.optim.Optimizer``.

    .. math::

        Δp = ε\,f\,(−½\,∂E_{TLE}/∂p) + γ\,ε\,P\,(−½\,∂E_G/∂p)

    ``p.grad`` holds ``∂E_TLE/∂p`` (from ``loss.backward()``); the problem-specific gradient
    ``∂E_G/∂p`` and the metric P are passed to :meth:`step`. Per-element step clipping and the
    cubic damping are per parameter group options, as the presets need them.

    Args:
        params: the controller's parameters (or param groups), leading dimension B.
        lr: ε (> 0 or ``[B]``).
        gamma: γ ≥ 0 (float or ``[B]``); 0 gives the unguided rule (Eq. 8).
        clip: per-element step bound.
        joint_clip: clip TLE + guidance step together (SeMoX) rather than separately (Sox).
        damping: cubic damping strength toward ``damping_target`` (Sox: 1e-5 on C).
        damping_target: the damping's target tensor (same shape as the parameter), or None.

    Example::

        opt = GuidedHomeokinesis([{"params": [ctrl.C], "clip": 0.05}, {"params": [ctrl.h]}],
                                 lr=0.1, gamma=0.01)
        opt.zero_grad()
        time_loop_error(ctrl, model, x, xi).sum().backward()
        gG = torch.autograd.grad(motor_teaching_error(ctrl, x, yG).sum(), [ctrl.C, ctrl.h])
        opt.step(guidance_grads=gG, metric=P)
    """

    def __init__(
        self,
        params: Iterable[Tensor] | Iterable[dict],
        lr: float | Tensor = 0.1,
        gamma: float | Tensor = 0.0,
        clip: float = 0.05,
        joint_clip: bool = False,
        damping: float = 0.0,
        damping_target: Tensor | None = None,
    ) -> None:
        for name, val in (("lr", lr), ("gamma", gamma)):
            bad = bool((val < 0).any()) if isinstance(val, Tensor) else val < 0
            if bad:
                raise ValueError(f"Invalid {name} value: {val} (must be >= 0)")
        if clip <= 0:
            raise ValueError(f"Invalid clip value: {clip} (must be > 0)")
        if damping < 0:
            raise ValueError(f"Invalid damping value: {damping} (must be >= 0)")
        defaults = dict(
            lr=lr, gamma=gamma, clip=clip, joint_clip=joint_clip, damping=damping,
            damping_target=damping_target,
        )
        super().__init__(params, defaults)

    def __setstate__(self, state: dict) -> None:
        super().__setstate__(state)
        for group in self.param_groups:
            group.setdefault("joint_clip", False)
            group.setdefault("damping", 0.0)
            group.setdefault("damping_target", None)

    @torch.no_grad()
    def step(  # type: ignore[override]
        self,
        closure: Callable[[], Tensor] | None = None,
        *,
        guidance_grads: Sequence[Tensor | None] | None = None,
        metric: Tensor | None = None,
        scale: float | Tensor = 1.0,
        guidance_mask: Tensor | None = None,
    ) -> Tensor | None:
        """One guided step.

        Args:
            closure: re-evaluates the TLE and calls backward (optional, as in torch.optim).
            guidance_grads: ``∂E_G/∂p`` for every parameter, in the order of the param groups'
                parameters (flattened), or None (no guidance: exactly Eq. 8).
            metric: the preconditioner P ``[B, m, m]`` (None: identity).
            scale: factor on the TLE step (SeMoX's root-error factor).
            guidance_mask: ``[B]`` bools, robots whose guidance applies.
        """
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        k = 0
        for group in self.param_groups:
            params = group["params"]
            gg = None
            if guidance_grads is not None:
                gg = list(guidance_grads[k : k + len(params)])
            k += len(params)
            state_step = []
            for p in params:
                st = self.state[p]
                st["step"] = st.get("step", 0) + 1
                state_step.append(st["step"])
            target = group["damping_target"]
            guided_step(
                params,
                [p.grad for p in params],
                gg,
                lr=group["lr"],
                gamma=group["gamma"],
                clips=[group["clip"]] * len(params),
                metric=metric,
                scale=scale,
                joint_clip=group["joint_clip"],
                damping=[group["damping"]] * len(params),
                damping_targets=[target] * len(params),
                guidance_mask=guidance_mask,
            )
        return loss
