"""DEP: differential extrinsic plasticity (Der & Martius, PNAS 112(45), 2015).

The self-organising rule that followed homeokinesis: a controller ``y = tanh(κ C̃ x + h)`` whose
matrix C is a differential Hebbian correlation of the sensor velocities, routed through a fixed
inverse model M, with a delay. Written from the rule as the paper states it (checked against
DEP-RL's public implementation, Schumacher et al., ICLR 2023, MIT licence, whose defaults it
takes; no code copied). docs/dep.md gives the
equations, their sources, the choices made here and the measured runs.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from ._checks import batch_len, check_choice, check_float, finite, per_robot, positive_int
from ._types import PerRobot
from .agent import Agent

__all__ = ["DEP", "NORMALISATIONS", "Q_NORMS", "AVERAGINGS"]

#: how C is normalised before it acts: per motor row of the motor response R = C Mᵀ
#: ("independent"), by the Frobenius norm of R ("global"), or not at all ("none")
NORMALISATIONS = ("independent", "global", "none")
#: how q = C̃ x is normalised before the gain κ: to unit length ("l2"), by its largest entry
#: ("max"), or not at all ("none")
Q_NORMS = ("l2", "max", "none")
#: how the correlations are averaged: a sum over the last τ steps ("window", DEP-RL's) or a
#: leaky integrator with time constant τ steps ("exponential", the paper's τ Ċ = … − C)
AVERAGINGS = ("window", "exponential")

#: the regularisation of every normalisation, 10⁻³² (DEP-RL's regularization = 32)
REG = 1e-32
#: the largest step of the bias per control step (DEP-RL's clip)
BIAS_CLIP = 0.05


class DEP(Agent):
    """Differential extrinsic plasticity as a batched agent: ``[B, n]`` sensors -> ``[B, m]`` motors.

    Call t with sensors ``x_t`` (all per robot b; ``ẋ`` are differences of consecutive steps):

    1. smoothing: ``x̄_t = x̄_{t−1} + (x_t − x̄_{t−1}) / s`` (``x̄_0 = x_0``), ``ẋ_t = x̄_t − x̄_{t−1}``
       (``ẋ_0 = 0``);
    2. the inverse model's motor change ``μ_t = M ẋ_t`` (the paper's "inverse prediction": the
       motor change that a sensor change implies, ``ẏ ≈ M ẋ``);
    3. the DEP rule, the paper's differential Hebbian law ``τ Ċ = μ_t ẋ_{t−Δt}ᵀ − C`` (docs/dep.md
       gives the sources; the paper's equation numbers are not cited, they were not checked
       here), with ``averaging="exponential"``:
       ``C_t = C_{t−1} + (μ_t ẋ_{t−Δt}ᵀ − C_{t−1}) / τ``, or with ``averaging="window"`` (DEP-RL's,
       no recency weighting): ``C_t = Σ_{s=0}^{τ−1} μ_{t−s} ẋ_{t−s−Δt}ᵀ`` (terms before the first
       call are zero);
    4. normalisation of the motor response ``R = C Mᵀ`` (``[m, m]``): ``C̃_i = C_i / (‖R_i‖ + ϵ)``
       per motor row ("independent"), ``C̃ = C / (‖R‖_F + ϵ)`` ("global") or ``C̃ = C``; ϵ = 10⁻³²;
    5. the bias rule ``h ← h − clip_{0.05}(β y_{t−1}) − δ h`` (β = ``bias_rate``, δ = ``bias_decay``);
    6. the motor values ``q = (C̃ + G) x̄_t`` (G: the teaching matrix below, zero without
       teaching), ``q ← q / (‖q‖ + ϵ)`` ("l2", or by ``max|q_i|``, or not), ``y_t = tanh(κ q + h)``.

    With the "l2" q-normalisation this is DEP-RL's action (its κ before the q-normalisation
    cancels there; here κ is applied once, after it).

    The inverse model M (``[m, n]``, a per-robot buffer ``M``, ``[B, m, n]``) is
    ``model_scale · [I 0]``: the first min(n, m) sensors pair with the first min(n, m) motors. For
    the robots of this project whose sensors measure what the motors set (the ARMBAND's joint
    angles and servo targets, n = m; the TWOWHEELED's wheel speeds) that is M = I
    (``model_scale = 1``); DEP-RL's muscles shorten when activated, hence its M = −I
    (``model_scale = −1``). For a robot whose sensors are not its motors' quantities, the extra
    sensors (n > m) take part in the correlations through ``ẋ_{t−Δt}`` only, and the extra motors
    (m > n) have zero rows of M (they learn from teaching only); set ``agent.M`` for another model.

    Guidance (the project's teachers): a pending motor target ``y^G`` (``set_motor_teaching``, a
    teacher of :class:`~gso_torch.GuidedAgent`) is a term of the controller's update, the
    teaching error's delta rule on a teaching matrix G beside the normalised DEP matrix:
    ``G ← G + γ (y^G − y_{t−1}) x̄_{t−1}ᵀ``, the same error as SeMoX's teaching term (Eq. 10 of
    Martius & Herrmann 2011) without its preconditioning and g' (with κ = 100 the motors
    saturate, g' ≈ 0). It stops growing once the motors do what the target says (the error is
    then zero); it is not reset when teaching stops. For the cross-motor teacher
    (``y^G_i = y_{π(i)}``) G grows the coupling ``G_{i, π(i)}`` of Eqs. 11–13: C̃ + G is DEP
    with a taught cross-motor coupling. docs/dep.md says why not the alternatives (guiding
    through M, or the target's change in μ) and what they measured. Sensor targets map to motor
    targets through M (``y^G = clip_0.95(M x^G)``).

    Args:
        n_sensors: n ≥ 1.
        n_motors: m ≥ 1.
        kappa: κ > 0, the gain (DEP-RL: 100; per robot).
        tau: τ ≥ 1 control steps: the window length or the time constant (DEP-RL: 20).
        time_dist: Δt ≥ 0 control steps between the two velocities correlated (DEP-RL: 5).
        smoothing: s ≥ 1, the sensors' averaging (DEP-RL's s4avg: 2; 1 = none).
        bias_rate: β ≥ 0 (DEP-RL: 2e-5).
        bias_decay: δ in [0, 1] (DEP-RL: 0.001).
        normalisation: one of :data:`NORMALISATIONS` (DEP-RL: "independent").
        q_norm: one of :data:`Q_NORMS` (DEP-RL: "l2").
        averaging: one of :data:`AVERAGINGS` (DEP-RL: "window").
        model_scale: the inverse model M = model_scale · [I 0] (finite; 1 for servo robots).
        gamma_teach: γ ≥ 0 of the teaching term, per robot.
        batch_size: B robots (None: set by the first call).
        nonfinite: ``"raise"`` or ``"hold"`` for NaN/Inf sensor values.
        dtype, device: as usual.
    """

    M: Tensor
    C: Tensor
    C_norm: Tensor
    h: Tensor
    kappa: Tensor
    gamma_teach: Tensor
    x_smooth: Tensor
    xdot_hist: Tensor
    mu_hist: Tensor
    y_prev2: Tensor
    G: Tensor

    def __init__(
        self,
        n_sensors: int,
        n_motors: int,
        kappa: PerRobot = 100.0,
        tau: int = 20,
        time_dist: int = 5,
        smoothing: float = 2.0,
        bias_rate: float = 2e-5,
        bias_decay: float = 1e-3,
        normalisation: str = "independent",
        q_norm: str = "l2",
        averaging: str = "window",
        model_scale: float = 1.0,
        gamma_teach: PerRobot = 0.0,
        *,
        batch_size: int | None = None,
        nonfinite: str = "raise",
        dtype: torch.dtype = torch.float64,
        device: torch.device | str | None = None,
    ) -> None:
        super().__init__(n_sensors, n_motors, batch_size, nonfinite=nonfinite, dtype=dtype, device=device)
        self.tau = positive_int("tau", tau)
        self.time_dist = positive_int("time_dist", time_dist, minimum=0)
        self.smoothing = check_float("smoothing", smoothing, 1.0)
        self.bias_rate = check_float("bias_rate", bias_rate, 0.0)
        self.bias_decay = check_float("bias_decay", bias_decay, 0.0, 1.0)
        self.normalisation = check_choice("normalisation", normalisation, NORMALISATIONS)
        self.q_norm = check_choice("q_norm", q_norm, Q_NORMS)
        self.averaging = check_choice("averaging", averaging, AVERAGINGS)
        self.model_scale = finite("model_scale", model_scale)
        self._hyper = dict(kappa=kappa, gamma_teach=gamma_teach)
        longest = max(batch_len(v) for v in self._hyper.values())
        if self._lazy_batch and longest > 1:
            self.batch_size, self._lazy_batch = longest, False
        self._build()
        if not bool((self.kappa > 0).all()):
            raise ValueError(f"kappa must be a finite number > 0 (or one per robot), got {kappa!r}")

    def _build(self) -> None:
        B, n, m = self.batch_size, self.n_sensors, self.n_motors
        dt, dev = self.dtype, self._device
        for k, v in self._hyper.items():
            self.register_buffer(k, per_robot(k, v, B, dt, dev))
        M = self.model_scale * torch.eye(m, n, dtype=dt, device=dev)
        self.register_buffer("M", M.expand(B, m, n).clone())
        self.register_buffer("C", torch.zeros(B, m, n, dtype=dt, device=dev))
        self.register_buffer("C_norm", torch.zeros(B, m, n, dtype=dt, device=dev))
        self.register_buffer("h", torch.zeros(B, m, dtype=dt, device=dev))
        self.register_buffer("x_smooth", torch.zeros(B, n, dtype=dt, device=dev))
        # newest first: xdot_hist[:, s] = ẋ_{t−s}, mu_hist[:, s] = μ_{t−s}
        self.register_buffer("xdot_hist", torch.zeros(B, self.tau + self.time_dist, n, dtype=dt, device=dev))
        self.register_buffer("mu_hist", torch.zeros(B, self.tau, m, dtype=dt, device=dev))
        self.register_buffer("y_prev2", torch.zeros(B, m, dtype=dt, device=dev))
        self.register_buffer("G", torch.zeros(B, m, n, dtype=dt, device=dev))
        self._init_history()

    # --- the rule -------------------------------------------------------------------------
    def _teach(self) -> None:
        """``G += γ (y^G − y_{t−1}) x̄_{t−1}ᵀ`` for the robots with a pending target; consumes it."""
        if not bool(self.teach_pending.any()):
            return
        error = torch.where(self.teach_pending[:, None], self.teach_target - self.y_prev, 0.0)
        self.G.add_(torch.einsum("bm,bn->bmn", self.gamma_teach[:, None] * error, self.x_smooth))
        self.teach_pending.fill_(False)

    def _learn_and_act(self, x: Tensor) -> Tensor:
        first = self._t == 0
        self._teach()  # with x̄_{t−1}, before the smoothing moves it
        x_bar = x.clone() if first else self.x_smooth + (x - self.x_smooth) / self.smoothing
        xdot = torch.zeros_like(x) if first else x_bar - self.x_smooth
        self.x_smooth.copy_(x_bar)
        mu = torch.einsum("bmn,bn->bm", self.M, xdot)
        # the inverse model's error: the motor change of the last step against M ẋ
        self.diag_prediction_error.copy_(((mu - (self.y_prev - self.y_prev2)) ** 2).mean(-1))
        self.diag_tle.copy_((xdot**2).mean(-1))  # DEP has no TLE: the sensor speed it feeds on
        self.y_prev2.copy_(self.y_prev)

        self.xdot_hist.copy_(torch.cat([xdot[:, None], self.xdot_hist[:, :-1]], dim=1))
        self.mu_hist.copy_(torch.cat([mu[:, None], self.mu_hist[:, :-1]], dim=1))
        d = self.time_dist
        if self.averaging == "window":
            self.C.copy_(torch.einsum("bsm,bsn->bmn", self.mu_hist, self.xdot_hist[:, d:d + self.tau]))
        else:
            hebb = torch.einsum("bm,bn->bmn", mu, self.xdot_hist[:, d])
            self.C.add_((hebb - self.C) / self.tau)

        if self.normalisation == "none":
            self.C_norm.copy_(self.C)
        else:
            R = torch.einsum("bmn,bkn->bmk", self.C, self.M)  # C Mᵀ
            if self.normalisation == "independent":
                scale = 1.0 / (torch.linalg.vector_norm(R, dim=-1, keepdim=True) + REG)
            else:
                scale = 1.0 / (torch.linalg.matrix_norm(R)[:, None, None] + REG)
            self.C_norm.copy_(self.C * scale)

        step = torch.clamp(self.bias_rate * self.y_prev, -BIAS_CLIP, BIAS_CLIP)
        self.h.sub_(step + self.bias_decay * self.h)

        q = torch.einsum("bmn,bn->bm", self.C_norm + self.G, x_bar)
        if self.q_norm == "l2":
            q = q / (torch.linalg.vector_norm(q, dim=-1, keepdim=True) + REG)
        elif self.q_norm == "max":
            q = q / (q.abs().amax(-1, keepdim=True) + REG)
        return torch.tanh(self.kappa[:, None] * q + self.h)

    # --- the common surface ---------------------------------------------------------------
    def set_sensor_teaching(self, target: Tensor | np.ndarray) -> None:
        """A sensor target ``x^G`` as the motor target ``clip_0.95(M x^G)`` (the inverse model)."""
        xb = self._as_batch(target, "target", self.n_sensors)
        if not bool(torch.isfinite(xb).all()):
            raise ValueError("target contains NaN or Inf")
        with torch.no_grad():
            y_target = torch.einsum("bmn,bn->bm", self.M, xb.expand(self.batch_size, -1))
        self.set_motor_teaching(y_target.clamp(-0.95, 0.95))

    def diagnostics(self) -> dict[str, Tensor]:
        """Per-robot values ``[B]`` of the last step.

        ``prediction_error``: the inverse model's error ``mean((M ẋ_t − (y_{t−1} − y_{t−2}))²)``;
        ``tle``: DEP has no time-loop error, the tag carries the sensor speed ``mean(ẋ_t²)`` (the
        quantity DEP's rule feeds on; also as ``sensor_speed``); ``norm_C``: ‖C‖_F (the raw
        correlations), ``norm_C_normalised``: ‖C̃‖_F; ``norm_G``: ‖G‖_F, the taught part;
        ``norm_A``: ‖M‖_F, the model's norm.
        """
        return dict(
            tle=self.diag_tle.clone(),
            prediction_error=self.diag_prediction_error.clone(),
            sensor_speed=self.diag_tle.clone(),
            norm_C=torch.linalg.matrix_norm(self.C),
            norm_C_normalised=torch.linalg.matrix_norm(self.C_norm),
            norm_G=torch.linalg.matrix_norm(self.G),
            norm_A=torch.linalg.matrix_norm(self.M),
        )
