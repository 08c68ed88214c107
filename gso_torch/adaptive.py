"""A guidance factor γ that adapts itself (docs/adaptive_gamma.md).

The paper (Discussion) proposes: "Since the learning is very fast and the performance changes
gradually with changing γ, the guidance factor could be adapted automatically."

:class:`AdaptiveGamma` is such a rule. It is called every few control steps with what the robot
itself has, and moves γ multiplicatively (in log γ) within ``[gamma_min, gamma_max]``:

- **down** while guidance dominates: the motor values are synchronised and frozen, i.e. their
  spread across motors ``s = std_i y_i`` (smoothed) is below ``spread_min`` while their size
  ``a = rms_i y_i`` (smoothed) is at least ``amp_min`` (all motors at one value away from rest);
- else **up** while the behaviour does not follow the teaching:
  ``signal="teaching_error"``: the motors are quiet (``a < amp_min``: the coupling, which
  passes only values with ``|y| ≥ θ``, is not engaged), or static (their change since the last
  update ``c = rms_i (y_i − y_i^{last})``, smoothed, below ``change_min``: a static pattern that
  is not synchronised cannot satisfy ``y_i(t) = y_{π(i)}(t − 1)`` for a cyclic π), or the relative teaching error
  ``r = ‖y^G − y‖² / (m s²)`` (paper Eq. 10, divided by the spread so that a frozen ring does
  not look like a perfect pupil) is above ``error_max``;
  ``signal="task_speed"`` (a task measure, not a signal the robot has): the smoothed speed in the
  desired direction ``D v`` (D = 2k − 1) is below ``speed_min``;
- else γ stays.

γ is written into the controller's guidance buffer (``gamma_teach`` of SeMoX, ``gamma`` of Sox)
in place. The state (γ, the smoothed signals, the update count, the running sum of γ) is in
buffers, so ``state_dict`` / ``load_state_dict`` resume it bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

__all__ = ["AdaptiveGamma", "SIGNALS"]

#: What tells the rule that the behaviour does not follow the teaching.
SIGNALS = ("teaching_error", "task_speed")


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(f) or f < 0 or (f == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return f


class AdaptiveGamma(nn.Module):
    """The γ controller: raise γ while the behaviour does not follow the teaching, lower it when
    guidance dominates (the synchronised, frozen state).

    Args:
        batch_size: B robots (one γ each).
        gamma0: The start value of γ (inside the bounds).
        gamma_min, gamma_max: The bounds, 0 < gamma_min <= gamma_max.
        rate_up, rate_down: Change of ln γ per second of the rule's clock while raising or
            lowering (γ doubles in ln 2 / rate_up seconds).
        spread_min: Below this smoothed spread of the motor values across motors, guidance
            dominates: γ goes down.
        amp_min: The rms of the motor values below which they count as quiet (not frozen).
        change_min: The smoothed rms change of the motor values between updates below which
            they count as static (``"teaching_error"``).
        error_max: ``signal="teaching_error"``: above this relative teaching error γ goes up.
        speed_min: ``signal="task_speed"``: below this speed in the desired direction (m/s) γ
            goes up.
        tau: Smoothing time constant of the signals, s.
        signal: One of :data:`SIGNALS`.
        n_motors: m (0: taken from the first :meth:`update`).
        direction: The desired direction D (+1 or −1) of ``"task_speed"`` where the teacher has
            no k(t) (with a k(t), the runner passes D = 2k − 1).
        dtype: Of the buffers.
    """

    gamma: Tensor
    spread: Tensor
    amp: Tensor
    change: Tensor
    y_last: Tensor
    error: Tensor
    speed: Tensor
    updates: Tensor
    known: Tensor
    gamma_sum: Tensor

    def __init__(
        self,
        batch_size: int = 1,
        *,
        gamma0: float = 0.003,
        gamma_min: float = 0.0005,
        gamma_max: float = 0.03,
        rate_up: float = 0.05,
        rate_down: float = 0.1,
        spread_min: float = 0.1,
        amp_min: float = 0.3,
        change_min: float = 0.05,
        error_max: float = 1.0,
        speed_min: float = 0.3,
        tau: float = 5.0,
        signal: str = "teaching_error",
        direction: int = 1,
        n_motors: int = 0,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        super().__init__()
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        if signal not in SIGNALS:
            raise ValueError(f"signal must be one of {SIGNALS}, got {signal!r}")
        self.gamma_min = _positive("gamma_min", gamma_min)
        self.gamma_max = _positive("gamma_max", gamma_max)
        if self.gamma_max < self.gamma_min:
            raise ValueError(f"gamma_max must be >= gamma_min={gamma_min}, got {gamma_max!r}")
        g0 = _positive("gamma0", gamma0)
        if not self.gamma_min <= g0 <= self.gamma_max:
            raise ValueError(f"gamma0 must be in [gamma_min, gamma_max] = [{gamma_min}, {gamma_max}], got {gamma0!r}")
        self.rate_up = _positive("rate_up", rate_up, allow_zero=True)
        self.rate_down = _positive("rate_down", rate_down, allow_zero=True)
        self.spread_min = _positive("spread_min", spread_min, allow_zero=True)
        self.amp_min = _positive("amp_min", amp_min, allow_zero=True)
        self.change_min = _positive("change_min", change_min, allow_zero=True)
        self.error_max = _positive("error_max", error_max)
        self.speed_min = float(speed_min)
        if not math.isfinite(self.speed_min):
            raise ValueError(f"speed_min must be a finite number, got {speed_min!r}")
        self.tau = _positive("tau", tau)
        self.signal = signal
        if direction not in (-1, 1):
            raise ValueError(f"direction must be 1 or -1, got {direction!r}")
        self.direction = int(direction)
        self.batch_size = batch_size
        self.register_buffer("gamma", torch.full((batch_size,), g0, dtype=dtype))
        self.register_buffer("spread", torch.zeros(batch_size, dtype=dtype))
        self.register_buffer("amp", torch.zeros(batch_size, dtype=dtype))
        self.register_buffer("change", torch.zeros(batch_size, dtype=dtype))
        self.register_buffer("y_last", torch.zeros(batch_size, int(n_motors), dtype=dtype))
        # which of spread, amp, error, speed, change, y_last hold a value yet (all finite: the
        # runner's fault checks read every buffer)
        self.register_buffer("known", torch.zeros(6, dtype=torch.bool))
        self.register_buffer("error", torch.zeros(batch_size, dtype=dtype))
        self.register_buffer("speed", torch.zeros(batch_size, dtype=dtype))
        self.register_buffer("updates", torch.zeros((), dtype=torch.int64))
        self.register_buffer("gamma_sum", torch.zeros(batch_size, dtype=dtype))

    # ------------------------------------------------------------------ the rule
    def step(self, spread: Tensor | np.ndarray, amp: Tensor | np.ndarray, error: Tensor | np.ndarray,
             speed: Tensor | np.ndarray | None, dt: float,
             change: Tensor | np.ndarray | None = None) -> Tensor:
        """One update from raw signals (per robot, ``[B]``) over ``dt`` seconds; returns γ ``[B]``.

        Args:
            spread: ``std_i y_i``, the spread of the motor values across motors.
            amp: ``rms_i y_i``, their size.
            change: ``rms_i (y_i − y_i^{last})``, their change since the last update (None:
                unknown, not static).
            error: The relative teaching error ``‖y^G − y‖² / (m s²)``.
            speed: The speed in the desired direction ``D v`` (m/s), or None where unknown.
            dt: Seconds since the last update (> 0).
        """
        dt = _positive("dt", dt)
        a = 1.0 - math.exp(-dt / self.tau)
        like = self.gamma
        signals = (self.spread, spread), (self.amp, amp), (self.error, error), (self.speed, speed), \
            (self.change, change)
        for i, (buf, raw) in enumerate(signals):
            if raw is None:
                continue
            val = torch.as_tensor(np.asarray(raw, dtype=np.float64), dtype=like.dtype).reshape(-1)
            val = val.expand(self.batch_size)
            buf.copy_(buf + a * (val - buf) if bool(self.known[i]) else val)
            self.known[i] = True
        quiet = self.amp < self.amp_min
        frozen = (self.spread < self.spread_min) & ~quiet
        if self.signal == "teaching_error":
            static = (self.change < self.change_min) & self.known[4]  # unknown: not static
            behind = quiet | static | (self.error > self.error_max)
        else:
            behind = (self.speed < self.speed_min) | ~self.known[3]  # unknown speed: behind
        log_change = torch.where(
            frozen, torch.full_like(like, -self.rate_down * dt),
            torch.where(behind, torch.full_like(like, self.rate_up * dt), torch.zeros_like(like)),
        )
        self.gamma.copy_((self.gamma * torch.exp(log_change)).clamp(self.gamma_min, self.gamma_max))
        self.gamma_sum.add_(self.gamma)
        self.updates.add_(1)
        return self.gamma

    def update(self, controller: Any, speed: Tensor | np.ndarray | None, dt: float) -> np.ndarray:
        """Read the signals from ``controller`` (a gso_torch agent: its last motor values and
        teaching target), update γ and write it into the controller; returns γ as numpy ``[B]``.

        Args:
            controller: The preset (:class:`~gso_torch.SeMoX` or :class:`~gso_torch.Sox`).
            speed: The speed in the desired direction ``D v`` per robot (``"task_speed"``).
            dt: Seconds since the last update.
        """
        # the controller may live on another device (the runner's controller.device): its two
        # [B, m] buffers come over once per update
        y = controller.y_prev.to(self.gamma.device)
        target = controller.teach_target.to(self.gamma.device)
        spread = y.std(dim=-1, unbiased=False)
        amp = y.pow(2).mean(-1).sqrt()
        m = y.shape[-1]
        err = ((target - y) ** 2).sum(-1) / (m * spread.clamp_min(1e-6) ** 2)
        if self.y_last.shape != y.shape:
            self.y_last = torch.zeros_like(y)
            self.known[5] = False
        change = (y - self.y_last).pow(2).mean(-1).sqrt() if bool(self.known[5]) else None
        self.y_last.copy_(y)
        self.known[5] = True
        gamma = self.step(spread, amp, err, speed, dt, change)
        self.write_to(controller)
        return gamma.detach().cpu().numpy().copy()

    def write_to(self, controller: Any) -> None:
        """Write γ into the controller's guidance buffer (in place: kernels keep their views)."""
        buf = getattr(controller, "gamma_teach", None)
        if buf is None:
            buf = getattr(controller, "gamma", None)
        if not isinstance(buf, Tensor):
            raise ValueError(f"the controller {type(controller).__name__} has no gamma_teach or gamma buffer")
        if self.gamma.shape != buf.shape and self.batch_size != 1:
            raise ValueError(f"the schedule has {self.batch_size} robots, the controller {buf.shape[0]}")
        buf.copy_(self.gamma.to(buf.dtype).expand_as(buf))

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        y_last = state_dict.get("y_last")
        if y_last is not None and y_last.shape != self.y_last.shape:
            self.y_last = torch.empty_like(y_last)
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    def mean_gamma(self) -> np.ndarray:
        """The mean of γ over the updates so far, per robot (γ0 before the first)."""
        n = int(self.updates)
        return ((self.gamma_sum / n) if n else self.gamma).cpu().numpy().copy()
