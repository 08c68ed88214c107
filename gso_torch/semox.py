"""SeMoX: homeokinesis with the motor-space time-loop error (the paper's ARMBAND controller)."""

from __future__ import annotations

import torch
from torch import Tensor

from ._checks import batch_len, check_choice, non_negative, per_robot, positive_int
from ._types import PerRobot
from .agent import Agent
from .controller import Controller
from .kernels import NUMPY, SemoxArrays, semox_step
from .models import LinearForwardModel

__all__ = ["SeMoX"]

KERNELS = ("auto", "numpy", "torch")


class SeMoX(Agent):
    """The SeMoX preset (docs/algorithm.md section 3): motor-space TLE, guidance in motor space.

    Call t with ``x_t`` returns ``y_t = tanh(C x_t + H)`` computed before learning. Learning,
    from call ``buffer_size + 1`` on, with ``x = x_{t−1}``:

    - ``ξ = x_t − (A y_{t−1} + B)``; a running mean ``a`` of ``mean|ξ|``; "pain" when
      ``mean|ξ| > 5 a`` skips the model step.
    - controller: the motor-space TLE direction ``ΔC = ε_C (χ (A v)ᵀ − ρ xᵀ)`` (see
      :func:`gso_torch.losses.motor_time_loop_error`), scaled by the root-error factor
      ``f = 0.1 / √(vᵀv + 1e-6)``; plus guidance (Eq. 9) preconditioned by
      ``P = (Lm Lmᵀ + 0.001 I)⁻¹``, ``Lm = G' C A``: continuity ``γ_cont (y_{t−1} − y_t) ⊙ g'``
      and teaching ``γ_teach (y^G − y_{t−1}) ⊙ g'`` (Eq. 10), not scaled by f;
      ``C += clip_0.01(f ΔC + ΔC_g)``, ``H += clip_0.1(f ΔH + ΔH_g)``.
    - model: ``A += clip_0.01(ε_A f_A ξ y_{t−1}ᵀ)``, ``B += clip_0.01(0.2 ε_A f_A ξ)`` with
      ``f_A = 0.1 / √(ξᵀξ + 1e-6)``.

    The step is :func:`gso_torch.kernels.semox_step`; with a cross-motor teacher
    (:class:`~gso_torch.CrossMotorCoupling`, Eqs. 11–13) its teaching term is the paper's
    guidance of the ARMBAND runs.

    Args:
        n_sensors: n ≥ 1.
        n_motors: m ≥ 1.
        c_init: C starts at ``c_init · I`` (the ARMBAND runs used 0.5–1.2).
        eps_c: ε_C ≥ 0.
        eps_a: ε_A ≥ 0.
        gamma_teach: γ for teaching targets (the paper's guidance factor γ_S), per robot.
        gamma_cont: γ for the continuity term (the ARMBAND runs used 0.005), per robot.
        root_error: bit 1 scales the controller step by f, bit 2 the model step by f_A (3: both).
        buffer_size: learning starts at call ``buffer_size + 1``.
        kernel: ``"auto"`` (numpy views on CPU, torch elsewhere), ``"numpy"`` or ``"torch"``:
            the array library that runs the closed-form step (equal results, tested).
        batch_size: B robots (None: set by the first call).
        nonfinite: ``"raise"`` or ``"hold"`` for NaN/Inf sensor values.
        dtype, device: as usual.
    """

    _kernel_state = SemoxArrays

    model: LinearForwardModel
    eps_c: Tensor
    eps_a: Tensor
    gamma_teach: Tensor
    gamma_cont: Tensor
    error_mean: Tensor
    _reg_eye: Tensor

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        c_init: float = 1.0,
        eps_c: PerRobot = 0.1,
        eps_a: PerRobot = 0.1,
        gamma_teach: PerRobot = 0.0,
        gamma_cont: PerRobot = 0.0,
        root_error: int = 3,
        buffer_size: int = 50,
        *,
        kernel: str = "auto",
        batch_size: int | None = None,
        nonfinite: str = "raise",
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__(n_sensors, n_motors, batch_size, nonfinite=nonfinite, dtype=dtype, device=device)
        self.root_error = check_choice("root_error", root_error, (0, 1, 2, 3))
        self.kernel = check_choice("kernel", kernel, KERNELS)
        self.c_init = non_negative("c_init", c_init)
        self.buffer_size = positive_int("buffer_size", buffer_size, minimum=0)
        self.learn_from = self.buffer_size + 1
        self._hyper = dict(eps_c=eps_c, eps_a=eps_a, gamma_teach=gamma_teach, gamma_cont=gamma_cont)
        longest = max(batch_len(v) for v in self._hyper.values())
        if self._lazy_batch and longest > 1:
            self.batch_size, self._lazy_batch = longest, False
        self._build()

    def _build(self) -> None:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        dt, dev = self.dtype, self._device
        self.controller = Controller(n, m, B, init_feedback=self.c_init, dtype=dt, device=dev)
        self.model = LinearForwardModel(n, m, B, extended=False, dtype=dt, device=dev)
        for k, v in self._hyper.items():
            self.register_buffer(k, per_robot(k, v, B, dt, dev))
        self.register_buffer("error_mean", torch.full((B,), 0.2, dtype=dt, device=dev))
        self._make_constants()
        self._init_history()

    def _make_constants(self) -> None:
        eye = torch.eye(self.n_motors, dtype=self.dtype, device=self._device)
        self.register_buffer("_reg_eye", 1e-3 * eye, persistent=False)

    @property
    def H(self) -> Tensor:
        """The controller bias (the reference's name for h)."""
        return self.controller.h

    def _state_arrays(self) -> dict[str, Tensor]:
        K, M = self.controller, self.model
        return dict(
            C=K.C, h=K.h, A=M.A, b=M.b, x=self.x_prev, y_prev=self.y_prev,
            error_mean=self.error_mean, eps_c=self.eps_c, eps_a=self.eps_a,
            gamma_cont=self.gamma_cont, gamma_teach=self.gamma_teach,
            teach_target=self.teach_target, teach_pending=self.teach_pending,
            reg_eye=self._reg_eye, diag_tle=self.diag_tle, diag_pe=self.diag_prediction_error,
        )

    def _learn_and_act(self, x_now: Tensor) -> Tensor:
        o, s = self._kernel_views()
        xn = x_now.numpy() if o is NUMPY else x_now
        y_now = o.tanh(o.mv(s.C, xn) + s.h)
        if self._t >= self.learn_from:
            semox_step(s, xn, y_now, root_error=self.root_error, ops=o)
        return torch.from_numpy(y_now) if o is NUMPY else y_now
