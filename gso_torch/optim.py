"""Guidance as an optimizer step (paper Eq. 9).

The homeokinetic step descends the time-loop error; guidance adds γ times the problem-specific
gradient, preconditioned by the metric that the time loop induces:

.. math::

    ΔC = −ε\\,\\frac{1}{2}\\frac{∂E_{TLE}}{∂C} − γ\\,ε\\,P\\,\\frac{1}{2}\\frac{∂E_G}{∂C},
    \\qquad P = (LLᵀ)^{-1} \\text{ carried into motor space}

Both presets step along ``−½ × gradient``, so their ε is twice a textbook step size; this module
makes that convention explicit (``HALF_GRADIENT``). With γ = 0 the step is exactly the unguided
rule (Eq. 8).

The update itself is :func:`gso_torch.kernels.guided_update`, the one the presets' learning
steps apply; this module gives it the interface of torch's optimizers. The two metrics
(docs/algorithm.md sections 2 and 3) are those of :mod:`gso_torch.kernels`:

- :func:`sensor_space_metric` (Sox): ``P = Aᵀ pinv(L)ᵀ pinv(L) A`` (= ``Aᵀ(LLᵀ)⁻¹A``).
- :func:`motor_space_metric` (SeMoX): ``P = (Lm Lmᵀ + λ I)⁻¹`` with ``Lm = G' C A``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import torch
from torch import Tensor
from torch.optim import Optimizer

from .kernels import TORCH, guided_update, motor_space_metric, sensor_space_metric
from .linalg import mv

__all__ = [
    "HALF_GRADIENT",
    "GuidedHomeokinesis",
    "guided_step",
    "sensor_space_metric",
    "motor_space_metric",
]

#: The presets step along −½ × gradient: ``Δp = lr · HALF_GRADIENT · ∂E/∂p``.
HALF_GRADIENT = -0.5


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
    """The guided homeokinetic update (paper Eq. 9) from gradients, in place.

    The functional form of :class:`GuidedHomeokinesis` (as ``torch.optim.sgd`` is of
    ``torch.optim.SGD``): it turns the gradients into the directions ``d = −½ ∂E_TLE/∂p`` and
    ``g = P (−½ ∂E_G/∂p)`` (P acts on the motor index, p's dim 1) and applies
    :func:`gso_torch.kernels.guided_update`, the update that the presets' learning steps apply:

    - ``joint_clip`` (SeMoX): ``p += clip(ε f d + γ ε g)``;
    - otherwise (Sox): ``p += clip(ε f d)``, ``p += clip(κ (p₀ − p)^{∘3})``, ``p += clip(γ ε g)``.

    Args:
        params: parameters, e.g. ``[C, h]`` with shapes ``[B, m, n]`` and ``[B, m]``.
        tle_grads: ``∂E_TLE/∂p`` per parameter (None: no TLE step for it).
        guidance_grads: ``∂E_G/∂p`` per parameter, or None for no guidance this step.
        lr: ε, a float or ``[B]``.
        gamma: γ, a float or ``[B]``. γ = 0 gives exactly the unguided rule (Eq. 8).
        clips: per-element step bound r of ``clip_r`` for each parameter.
        metric: the preconditioner P ``[B, m, m]``; None means the identity.
        scale: f, the factor on the TLE step only (SeMoX's root-error factor), float or ``[B]``.
        joint_clip: clip the sum of both steps once (SeMoX) instead of each step (Sox).
        damping: κ per parameter, the cubic pull ``κ (p₀ − p)^{∘3}`` toward ``damping_targets``.
        damping_targets: p₀ per parameter (None: no damping for it).
        guidance_mask: ``[B]`` bools, robots whose guidance applies this step.
    """
    descents = [None if g is None else HALF_GRADIENT * g for g in tle_grads]
    guidances: list[Tensor | None] | None = None
    if guidance_grads is not None:
        guidances = []
        for gg in guidance_grads:
            if gg is not None:
                gg = HALF_GRADIENT * gg
                if metric is not None:
                    gg = metric @ gg if gg.dim() == 3 else mv(metric, gg)
            guidances.append(gg)
        if guidance_mask is not None:
            gamma = gamma * guidance_mask.to(params[0].dtype)
    guided_update(
        params, descents, guidances, lr=lr, gamma=gamma, clips=clips, scale=scale,
        joint_clip=joint_clip, damping=damping, damping_targets=damping_targets, ops=TORCH,
    )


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
