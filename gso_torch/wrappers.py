"""Agents that wrap an agent with a teacher (paper section 4)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor, nn

from ._checks import check_bool, check_int, non_negative
from .adaptive import AdaptiveGamma
from .agent import Agent
from .teachers import CrossMotorTeacher, Teacher

__all__ = ["GuidedAgent", "CrossMotorCoupling"]


class GuidedAgent(nn.Module):
    """An agent plus a teacher, with the reference's timing (docs/algorithm.md section 4).

    At call t: read the last motor values ``y_{t−1}``, run the wrapped agent's step on ``x_t``,
    then ask the teacher for the target of the next learning step. ``teacher=None`` gives the
    plain agent.

    Names: ``guided.agent`` is the wrapped :class:`~gso_torch.agent.Agent` (a preset), and
    ``guided.agent.controller`` its :class:`~gso_torch.Controller` (``C``, ``h``: Eq. 2); the
    ``state_dict`` keys follow (``agent.controller.C``). ``load_state_dict`` also reads the keys
    of checkpoints written before this naming (``controller.controller.C``).

    Args:
        agent: a preset (:class:`~gso_torch.Sox`, :class:`~gso_torch.SeMoX`,
            :class:`~gso_torch.DeepSox`).
        teacher: a :class:`~gso_torch.teachers.Teacher` or None.
        gamma_schedule: an :class:`~gso_torch.adaptive.AdaptiveGamma` that sets the agent's
            γ (its state is part of this agent's ``state_dict``), or None (γ fixed). The runner
            calls its ``update`` every ``log_every`` steps.
    """

    t: Tensor

    def __init__(self, agent: Agent, teacher: Teacher | None = None,
                 gamma_schedule: AdaptiveGamma | None = None) -> None:
        super().__init__()
        if not isinstance(agent, Agent):
            raise ValueError(f"agent must be a gso_torch agent (Sox, SeMoX, DeepSox), got {type(agent).__name__}")
        if teacher is not None and not isinstance(teacher, Teacher):
            raise ValueError(f"teacher must be a gso_torch Teacher or None, got {type(teacher).__name__}")
        self.agent = agent
        self.teacher = teacher
        if gamma_schedule is not None and not isinstance(gamma_schedule, AdaptiveGamma):
            raise ValueError(f"gamma_schedule must be an AdaptiveGamma or None, got {type(gamma_schedule).__name__}")
        self.gamma_schedule = gamma_schedule
        if gamma_schedule is not None:
            gamma_schedule.write_to(agent)
        self.register_buffer("t", torch.zeros((), dtype=torch.int64))
        self._t = 0  # python mirror of the buffer t (no tensor read per step)
        self.teacher_enabled = True
        """Whether the teacher is asked for targets (:meth:`set_teacher_enabled`)."""

    def set_teacher_enabled(self, enabled: bool) -> None:
        """The teacher on or off from the next step on: off, it gives no targets (a target
        already pending is still used by the next learning step). Not part of the state_dict."""
        self.teacher_enabled = check_bool("enabled", enabled)

    def guidance_factor(self) -> Tensor:
        """The wrapped agent's guidance buffer γ ``[B]`` (``gamma_teach`` or ``gamma``), itself."""
        buf = getattr(self.agent, "gamma_teach", None)
        if not isinstance(buf, Tensor):
            buf = getattr(self.agent, "gamma", None)
        if not isinstance(buf, Tensor):
            raise ValueError(f"the agent {type(self.agent).__name__} has no gamma_teach or gamma buffer")
        return buf

    def set_gamma(self, gamma: float, robot: int | None = None) -> None:
        """γ of every robot (``robot`` None) or of robot ``robot``, from the next learning step.

        Written in place into the agent's guidance buffer (the kernels keep their views), and
        into the adaptive schedule's γ where there is one (it goes on adapting from there). An
        agent with a ``teaching`` switch (Sox, DeepSox) has it turned on by a γ > 0.
        """
        g = non_negative("gamma", gamma)
        buf = self.guidance_factor()
        with torch.no_grad():
            if robot is None:
                buf.fill_(g)
            else:
                buf[check_int("robot", robot, 0, buf.shape[0] - 1)] = g
            sched = self.gamma_schedule
            if sched is not None:
                if robot is None:
                    sched.gamma.fill_(g)
                else:
                    sched.gamma[check_int("robot", robot, 0, sched.gamma.shape[0] - 1)] = g
        if g > 0 and isinstance(getattr(self.agent, "teaching", None), bool):
            setattr(self.agent, "teaching", True)  # noqa: B010 - Sox and DeepSox only

    @property
    def n_sensors(self) -> int:
        return self.agent.n_sensors

    @property
    def n_motors(self) -> int:
        return self.agent.n_motors

    @property
    def batch_size(self) -> int:
        return self.agent.batch_size

    def step(self, x: Tensor | np.ndarray) -> Tensor:
        """One control step; returns ``y`` (``[m]`` or ``[B, m]``, as ``x``)."""
        ctrl = self.agent
        teacher = self.teacher if self.teacher_enabled else None
        h = ctrl._history_arrays()
        if h is not None and isinstance(teacher, CrossMotorTeacher) and ctrl._t > 0:
            return self._step_numpy(ctrl, teacher, h, x)
        last_y = ctrl.y_prev.clone()
        last_x = ctrl.x_prev.clone() if ctrl._t > 0 else None
        y = ctrl.step(x)
        if teacher is not None:
            t = self._t
            if last_y.shape[0] != ctrl.batch_size:  # the first call fixed a larger batch
                last_y = last_y.expand(ctrl.batch_size, -1)
            with torch.no_grad():
                target = teacher(t, last_y, ctrl.x_prev, last_x)
            if target is not None:
                if teacher.space == "sensor":
                    ctrl.set_sensor_teaching(target)
                else:  # the teacher's target is [B, m] and finite (built from finite y)
                    ctrl._set_teaching(target.to(ctrl.dtype))
        self.t.add_(1)
        self._t += 1
        return y

    def _step_numpy(self, ctrl: Agent, teacher: CrossMotorTeacher, h, x: Tensor | np.ndarray) -> Tensor:
        """:meth:`step` with a cross-motor teacher on CPU: the same values, the teacher and the
        history on numpy views of the agent's buffers (no torch op per step)."""
        last_y = h.y_prev.copy()
        y = ctrl.step(x)
        target = teacher.numpy_target(self._t, last_y)
        if target is not None:
            np.clip(target, -0.95, 0.95, out=h.teach_target)
            h.teach_pending[...] = True
        t = self.t.numpy()
        t += 1
        self.__dict__["_t"] = self._t + 1
        return y

    def k_at(self, t: int) -> int | None:
        return None if self.teacher is None else self.teacher.k_at(t)

    def set_motor_teaching(self, target: Tensor | np.ndarray) -> None:
        self.agent.set_motor_teaching(target)

    def set_sensor_teaching(self, target: Tensor | np.ndarray) -> None:
        self.agent.set_sensor_teaching(target)

    def last_motor_values(self) -> Tensor:
        return self.agent.last_motor_values()

    def diagnostics(self) -> dict[str, Tensor]:
        return self.agent.diagnostics()

    def state_dict(self, *args, **kwargs):
        sd = super().state_dict(*args, **kwargs)
        if self.teacher is not None:
            prefix = kwargs.get("prefix", "")
            for k, v in self.teacher.state_dict().items():
                sd[f"{prefix}teacher.{k}"] = v
        return sd

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        sd = dict(state_dict)
        teacher_sd = {k[len("teacher."):]: sd.pop(k) for k in list(sd) if k.startswith("teacher.")}
        agent_sd = {k.split(".", 1)[1]: sd.pop(k) for k in list(sd)
                    if k.startswith(("agent.", "controller."))}  # controller.: the earlier name
        self.agent.load_state_dict(agent_sd, strict=strict)
        sched_sd = {k[len("gamma_schedule."):]: sd.pop(k) for k in list(sd) if k.startswith("gamma_schedule.")}
        if self.gamma_schedule is not None:
            self.gamma_schedule.load_state_dict(sched_sd, strict=strict)
        if self.teacher is not None:
            self.teacher.load_state_dict(teacher_sd)
        if "t" in sd:
            self.t.copy_(sd.pop("t"))
        self._t = int(self.t)
        if strict and sd:
            raise RuntimeError(f"Unexpected key(s) in state_dict: {sorted(sd)}")


class CrossMotorCoupling(GuidedAgent):
    """Cross-motor coupling (paper section 4): an agent taught by its own motors.

    Args:
        agent: the preset to wrap (its ``gamma_teach``/``gamma`` is the guidance factor).
        perm: ``perm[i]`` is the source of motor i; None: ``π(i) = (i + k + ⌊m/2⌋) mod m``.
        threshold: θ; a source's value teaches only if its magnitude is at least θ.
        k, connections, switch_every, k_sequence: see :class:`~gso_torch.teachers.CrossMotorTeacher`.
    """

    def __init__(
        self,
        agent: Agent,
        perm: Sequence[int] | None = None,
        threshold: float = 0.4,
        *,
        k: int = 1,
        connections: int | None = None,
        switch_every: int | None = None,
        k_sequence: Sequence[int] = (0, 1),
    ) -> None:
        teacher = CrossMotorTeacher(
            agent.n_motors, k=k, perm=perm, connections=connections,
            switch_every=switch_every, k_sequence=k_sequence, threshold=threshold,
        )
        super().__init__(agent, teacher)
