"""SeMoX: homeokinesis with the motor-space time-loop error (the paper's ARMBAND controller)."""

from __future__ import annotations

import torch
from torch import Tensor

from ._checks import per_robot, positive_int
from ._types import PerRobot
from .agent import Agent
from .controller import Controller
from .linalg import clip, mv, outer, solve, solve_pinv
from .models import LinearForwardModel

__all__ = ["SeMoX"]


class SeMoX(Agent):
    """The SeMoX preset (ALGORITHM.md section 3): motor-space TLE, guidance in motor space.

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
        batch_size: B robots (None: set by the first call).
        nonfinite: ``"raise"`` or ``"hold"`` for NaN/Inf sensor values.
        dtype, device: as usual.
    """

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
        batch_size: int | None = None,
        nonfinite: str = "raise",
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__(n_sensors, n_motors, batch_size, nonfinite=nonfinite, dtype=dtype, device=device)
        if root_error not in (0, 1, 2, 3):
            raise ValueError(f"root_error must be one of 0, 1, 2, 3, got {root_error!r}")
        self.c_init = float(c_init)
        self.root_error = root_error
        self.buffer_size = positive_int("buffer_size", buffer_size, minimum=0)
        self.learn_from = self.buffer_size + 1
        self._hyper = dict(eps_c=eps_c, eps_a=eps_a, gamma_teach=gamma_teach, gamma_cont=gamma_cont)
        from .sox import _len

        longest = max(_len(v) for v in self._hyper.values())
        if self._lazy_batch and longest > 1:
            self.batch_size, self._lazy_batch = longest, False
        self._build()

    def _build(self) -> None:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        kw = dict(dtype=self.dtype, device=self._device)
        self.controller = Controller(n, m, B, init_feedback=self.c_init, **kw)
        self.model = LinearForwardModel(n, m, B, extended=False, **kw)
        for k, v in self._hyper.items():
            self.register_buffer(k, per_robot(k, v, B, self.dtype, self._device))
        self.register_buffer("error_mean", torch.full((B,), 0.2, **kw))
        self._reg_eye = 1e-3 * torch.eye(m, **kw)
        self._init_history()

    @property
    def H(self) -> Tensor:
        """The controller bias (the reference's name for h)."""
        return self.controller.h

    def _learn_and_act(self, x_now: Tensor) -> Tensor:
        y_now = self.controller(x_now)
        if int(self.t) >= self.learn_from:
            self._learn(self.x_prev, self.y_prev, x_now, y_now)
        return y_now

    def _learn(self, x: Tensor, y_prev: Tensor, x_now: Tensor, y_now: Tensor) -> None:
        # The closed form of motor_tle_descent_closed_form (tests hold the two equal), written
        # with solves instead of explicit inverses and no intermediate dicts: this is the hot
        # path of every ARMBAND run.
        K, M = self.controller, self.model
        C, H, A, B = K.C, K.h, M.A, M.b
        xi = x_now - (mv(A, y_prev) + B)
        e = xi.abs().mean(-1)
        self.error_mean.mul_(0.999).add_(0.001 * e)
        pain = e > 5.0 * self.error_mean

        eta = torch.tanh(solve_pinv(A, xi, 1e-3))
        tZ = torch.tanh(clip(mv(C, x) + H, 3.0) + clip(eta, 1.0))
        gp = 1.0 - tZ * tZ
        zeta = eta / gp
        R = C @ A
        Rt = R.transpose(-1, -2)
        chi = solve(R @ Rt + self._reg_eye, zeta)
        v = clip(mv(Rt, chi), 3.0)
        rho = 2.0 * tZ * chi * zeta
        vv = (v * v).sum(-1)
        # Guidance (Eq. 9) in motor space: P δ = (Lm Lmᵀ + 0.001 I)⁻¹ δ, Lm = G' R, with the
        # continuity and teaching terms summed (ALGORITHM.md section 3).
        delta = self.gamma_cont[:, None] * ((y_prev - y_now) * gp)
        teach = self.teach_pending & (self.gamma_teach != 0)
        if bool(teach.any()):
            d_teach = self.gamma_teach[:, None] * ((self.teach_target - y_prev) * gp)
            delta = delta + torch.where(teach[:, None], d_teach, torch.zeros_like(d_teach))
            self.teach_pending.logical_and_(~teach)
        Lm = gp.unsqueeze(-1) * R
        p_delta = solve(Lm @ Lm.transpose(-1, -2) + self._reg_eye, delta)
        eps_c = self.eps_c[:, None]
        f = (0.1 / torch.sqrt(vv + 1e-6))[:, None] if self.root_error & 1 else 1.0
        # C += clip_0.01(f ΔC + ΔC_g), H += clip_0.1(f ΔH + ΔH_g)
        step_c = (eps_c * f).unsqueeze(-1) * (outer(chi, mv(A, v)) - outer(rho, x))
        C.add_(clip(step_c + outer(eps_c * p_delta, x), 0.01))
        H.add_(clip((eps_c * f) * -rho + eps_c * p_delta, 0.1))
        # model (unless pain), A from before the controller step
        if self.root_error & 2:
            step_a = (self.eps_a * (0.1 / torch.sqrt((xi * xi).sum(-1) + 1e-6)))[:, None]
        else:
            step_a = self.eps_a[:, None]
        step_a = torch.where(pain[:, None], 0.0, step_a)
        A.add_(clip(step_a.unsqueeze(-1) * outer(xi, y_prev), 0.01))
        B.add_(clip(0.2 * step_a * xi, 0.01))
        self.diag_tle.copy_(vv)
        self.diag_prediction_error.copy_((xi * xi).sum(-1))

    def set_sensor_teaching(self, target) -> None:
        """Sensor teaching: ``y^G = clip_0.95(pinv(A)(x^G − b))`` with the current A, b."""
        from .losses import sensor_target_to_motor

        xb = self._as_batch(target, "target", self.n_sensors)
        if not bool(torch.isfinite(xb).all()):
            raise ValueError("target contains NaN or Inf")
        with torch.no_grad():
            yG = sensor_target_to_motor(self.model.A, self.model.b, xb.expand(self.batch_size, -1))
        self.set_motor_teaching(yG)

    def diagnostics(self) -> dict[str, Tensor]:
        return dict(
            tle=self.diag_tle.clone(),
            prediction_error=self.diag_prediction_error.clone(),
            norm_C=torch.linalg.matrix_norm(self.controller.C.detach()),
            norm_A=torch.linalg.matrix_norm(self.model.A.detach()),
        )

