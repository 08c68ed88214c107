"""Sox: homeokinesis with the sensor-space time-loop error (paper sections 2; Eqs. 5–10)."""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from ._checks import batch_len, check_bool, check_choice, non_negative, per_robot
from ._types import PerRobot
from .agent import Agent
from .autograd_rule import sox_step_autograd
from .controller import Controller
from .kernels import NUMPY, SoxArrays, sox_step
from .models import ForwardModel, LinearForwardModel

__all__ = ["Sox"]

BACKENDS = ("closed_form", "autograd")
KERNELS = ("auto", "numpy", "torch")


class Sox(Agent):
    """The Sox preset: sensor-space TLE (Eqs. 5–8) with guidance (Eqs. 9–10), docs/algorithm.md §2.

    Call t with ``x_t`` returns ``y_t = tanh(C x_t + h)`` (Eq. 2) computed before learning;
    learning (from call 10 on) uses ``x = x_{t−1}``, the motor values sent ``y_s = y_{t−1}`` and
    ``x' = x_t``: the model step on ``ξ = x' − (A y_s + S x + b)`` (Eqs. 3–4), the TLE step of
    the controller (Eq. 8) and, while a teaching target is pending and γ > 0 (the teaching
    variant), the guidance step ``ΔC = γ ε_C (P δ) xᵀ`` with ``P = Aᵀ(LLᵀ)⁻¹A`` and
    ``δ = (y^G − y_s) ⊙ g'`` (Eqs. 9–10). The step is :func:`gso_torch.kernels.sox_step`.

    Args:
        n_sensors: n ≥ 1.
        n_motors: m ≥ 1.
        teaching: enable guidance (targets are ignored otherwise).
        gamma: γ ≥ 0, the guidance factor; a float or one value per robot.
        init_feedback: f, C starts at ``f I``.
        eps_c: ε_C, controller step (along −½ × gradient).
        eps_a: ε_A, model step.
        damping: d, the cubic pull of A toward I and C toward 1.2 I, and the decay of S and b.
        causeaware: c_a (None: 0.01 with the extended model, 0 without).
        extended_model: learn ``S x`` in the model.
        model: None for the linear model, an ``nn.Module`` forward model (e.g.
            :class:`~gso_torch.MLPForwardModel`), or a callable ``(n, m, batch_size=, dtype=,
            device=) -> ForwardModel`` (a Hydra ``_partial_``).
        backend: ``"closed_form"`` (fast, the formulas of docs/algorithm.md) or ``"autograd"``
            (the losses of :mod:`gso_torch.losses` differentiated by autograd; required for
            non-linear models).
            The two are equal to rounding (tested).
        kernel: for the closed form, ``"auto"`` (numpy views on CPU, torch elsewhere),
            ``"numpy"`` or ``"torch"`` (equal results, tested).
        batch_size: B robots (None: set by the first call).
        nonfinite: ``"raise"`` or ``"hold"`` for NaN/Inf sensor values.
        dtype, device: as usual.
    """

    learn_from = 10
    _kernel_state = SoxArrays

    _model_factory: ForwardModel | Callable[..., ForwardModel] | None
    gamma: Tensor
    eps_c: Tensor
    eps_a: Tensor
    C0: Tensor
    A0: Tensor

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        teaching: bool = False,
        gamma: PerRobot = 0.01,
        init_feedback: float = 1.0,
        *,
        eps_c: PerRobot = 0.1,
        eps_a: PerRobot = 0.1,
        damping: float = 1e-5,
        causeaware: float | None = None,
        extended_model: bool = True,
        model: ForwardModel | Callable[..., ForwardModel] | None = None,
        backend: str = "closed_form",
        kernel: str = "auto",
        batch_size: int | None = None,
        nonfinite: str = "raise",
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__(n_sensors, n_motors, batch_size, nonfinite=nonfinite, dtype=dtype, device=device)
        check_choice("backend", backend, BACKENDS)
        self.teaching = check_bool("teaching", teaching)
        self.init_feedback = non_negative("init_feedback", init_feedback)
        self.damping = non_negative("damping", damping)
        self.extended_model = check_bool("extended_model", extended_model)
        ca = (0.01 if extended_model else 0.0) if causeaware is None else causeaware
        self.causeaware = non_negative("causeaware", ca)
        self.__dict__["_model_factory"] = model  # not a submodule: self.model is built from it
        self._hyper = dict(gamma=gamma, eps_c=eps_c, eps_a=eps_a)
        longest = max(batch_len(v) for v in self._hyper.values())
        if self._lazy_batch and longest > 1:  # per-robot values fix the batch size
            self.batch_size, self._lazy_batch = longest, False
        self.kernel = check_choice("kernel", kernel, KERNELS)
        self.backend = backend
        self._build()
        if not isinstance(self.model, LinearForwardModel):
            self.backend = "autograd"

    def _build(self) -> None:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        dt, dev = self.dtype, self._device
        self.controller = Controller(n, m, B, init_feedback=self.init_feedback, dtype=dt, device=dev)
        factory = self._model_factory
        if factory is None:
            self.model = LinearForwardModel(n, m, B, extended=self.extended_model, dtype=dt, device=dev)
        elif isinstance(factory, ForwardModel):
            if factory.batch_size != B or factory.n_sensors != n or factory.n_motors != m:
                raise ValueError(
                    f"model has (n, m, B) = ({factory.n_sensors}, {factory.n_motors}, "
                    f"{factory.batch_size}), the agent needs ({n}, {m}, {B})"
                )
            self.model = factory.to(dtype=dt, device=dev)
        elif callable(factory):
            self.model = factory(n, m, batch_size=B, dtype=dt, device=dev)
        else:
            raise ValueError(f"model must be a ForwardModel, a factory or None, got {factory!r}")
        for k, v in self._hyper.items():
            self.register_buffer(k, per_robot(k, v, B, self.dtype, self._device))
        self.register_buffer("C0", 1.2 * torch.eye(m, n, dtype=dt, device=dev))
        self.register_buffer("A0", torch.eye(n, m, dtype=dt, device=dev))
        self._init_history()

    # ----------------------------------------------------------------------------------------
    def _guidance_mask(self) -> Tensor | None:
        if not self.teaching:
            return None
        mask = self.teach_pending & (self.gamma > 0)
        return mask if bool(mask.any()) else None

    def _state_arrays(self) -> dict[str, Tensor]:
        K, M = self.controller, self.model
        if not isinstance(M, LinearForwardModel):
            return {}
        return dict(
            C=K.C, h=K.h, A=M.A, S=M.S, b=M.b, x=self.x_prev, y_s=self.y_prev,
            eps_c=self.eps_c, eps_a=self.eps_a, gamma=self.gamma, C0=self.C0, A0=self.A0,
            teach_target=self.teach_target, teach_pending=self.teach_pending,
            diag_tle=self.diag_tle, diag_pe=self.diag_prediction_error,
        )

    def _learn_and_act(self, x_now: Tensor) -> Tensor:
        if self.backend != "closed_form":
            y_now = self.controller(x_now)
            if self._t >= self.learn_from:
                self._learn_autograd(self.x_prev, self.y_prev, x_now)
            return y_now
        o, s = self._kernel_views()
        xn = x_now.numpy() if o is NUMPY else x_now
        y_now = o.tanh(o.mv(s.C, xn) + s.h)
        if self._t >= self.learn_from:
            sox_step(s, xn, teaching=self.teaching, damping=self.damping,
                     causeaware=self.causeaware, extended=self.extended_model, ops=o)
        return torch.from_numpy(y_now) if o is NUMPY else y_now

    def _learn_autograd(self, x: Tensor, y_s: Tensor, x_next: Tensor) -> None:
        """The learning step by autograd: the general rule DeepSox runs
        (:func:`gso_torch.autograd_rule.sox_step_autograd`) with the paper's controller."""
        mask = self._guidance_mask()
        tle, pe = sox_step_autograd(
            self.controller, self.model, x, y_s, x_next, eps_c=self.eps_c, eps_a=self.eps_a,
            gamma=self.gamma, guide=mask, teach_target=self.teach_target, damping=self.damping,
            causeaware=self.causeaware, damping_targets=[self.C0, None], A0=self.A0,
        )
        if mask is not None:
            self.teach_pending.logical_and_(~mask)
        self.diag_tle.copy_(tle)
        self.diag_prediction_error.copy_(pe)
