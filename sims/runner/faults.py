"""The fault checks of a run: which robot of a batch to stop, and why (docs/reliability.md).

The bounds, their config keys (``faults.<key>``) and their defaults are :class:`FaultBounds`;
the config schema (``sims.runner.config.FaultConfig``) extends it, and the loop applies
:class:`FaultChecks` after each TensorBoard dump. A robot that fails a check is stopped (its
motors held at zero), its data up to there is kept, and the checkpoint before the first fault is
copied to ``checkpoint_last_good.pt``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from gso_torch.protocols import AgentLike
from sims.robots.protocol import RobotState

__all__ = ["FaultBounds", "FAULT_KEYS", "FaultChecks", "agent_tensor", "freeze_diverged"]


@dataclass
class FaultBounds:
    """Bounds of the fault checks; beyond one a robot is stopped (``faults.<field>`` in the config)."""

    max_param: float = 1e3
    """Largest allowed |C_ij| of a robot's controller (diverged beyond it)."""
    max_prediction_error: float = 1e4
    """Largest allowed prediction error of a robot's forward model (diverged beyond it)."""
    max_closure_gap: float = 0.5
    """Largest allowed gap of the ring's closing hinge, m (physics blow-up beyond it)."""
    max_speed: float = 50.0
    """Largest allowed centre-of-mass speed, m/s (physics blow-up beyond it)."""


#: The config keys of the bounds, ``faults.<key>``.
FAULT_KEYS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(FaultBounds))


def agent_tensor(agent: AgentLike, name: str, ndim: int) -> torch.Tensor | None:
    """The agent's state tensor ``name`` (or ``*.name``) with ``ndim`` dimensions, if it has one.

    The controller matrix is ``agent_tensor(agent, "C", 3)`` (``[B, m, n]``), the count of held
    non-finite sensor values ``agent_tensor(agent, "nonfinite_count", 1)`` (``[B]``).
    """
    for key, value in agent.state_dict().items():
        if (key == name or key.endswith("." + name)) and isinstance(value, torch.Tensor) \
                and value.ndim == ndim:
            return value
    return None


class FaultChecks:
    """Per-robot checks of agent parameters, prediction error and physics.

    Args:
        agent: The batched agent (its floating state tensors with a leading batch dimension
            are checked for NaN/Inf; its ``C`` against ``max_param``).
        batch_size: B.
        bounds: The bounds.
    """

    def __init__(self, agent: AgentLike, batch_size: int, bounds: FaultBounds) -> None:
        B = batch_size
        self.B = B
        self.bounds = bounds
        self.C = agent_tensor(agent, "C", 3)
        self.tensors = [v for v in agent.state_dict().values()
                        if isinstance(v, torch.Tensor) and v.is_floating_point()
                        and v.ndim >= 1 and v.shape[0] == B]

    def reasons(self, diag: Mapping[str, np.ndarray], st: RobotState) -> list[str | None]:
        """Per robot: why it must be stopped (the first failed check), or ``None``."""
        B, lim = self.B, self.bounds
        why: list[str | None] = [None] * B

        def flag(bad: Any, text: str | None = None,
                 value: np.ndarray | None = None, fmt: str = "") -> None:
            for b in np.flatnonzero(np.asarray(bad)):
                if why[b] is None:
                    why[b] = text if value is None else fmt.format(float(value[b]))

        bad = np.zeros(B, dtype=bool)
        if self.tensors:  # on the agent's device, all tensors in one check and one read back
            every = torch.cat([v.detach().reshape(B, -1) for v in self.tensors], dim=1)
            bad = (~torch.isfinite(every).all(1)).cpu().numpy()
        flag(bad, "diverged: non-finite agent parameters")
        if self.C is not None:
            cmax = self.C.detach().abs().reshape(B, -1).amax(1).cpu().numpy()
            flag(cmax > lim.max_param, value=cmax,
                 fmt=f"diverged: max |C| = {{:.3g}} > faults.max_param = {lim.max_param:g}")
        pe = diag.get("prediction_error")
        if pe is not None:
            pe = np.broadcast_to(pe, (B,))
            flag(~(pe <= lim.max_prediction_error), value=pe,
                 fmt="diverged: prediction error {:.3g} > "
                     f"faults.max_prediction_error = {lim.max_prediction_error:g}")
        flag(~np.isfinite(np.asarray(st.com, dtype=np.float64)).all(1),
             "physics blow-up: non-finite centre of mass")
        gap = np.broadcast_to(np.asarray(st.closure_gap, dtype=np.float64), (B,))
        flag(~(gap <= lim.max_closure_gap), value=gap,
             fmt="physics blow-up: ring closure gap {:.3g} m > "
                 f"faults.max_closure_gap = {lim.max_closure_gap:g} m")
        speed = np.linalg.norm(np.asarray(st.com_vel, dtype=np.float64).reshape(B, -1), axis=1)
        flag(~(speed <= lim.max_speed), value=speed,
             fmt="physics blow-up: centre-of-mass speed {:.3g} m/s > "
                 f"faults.max_speed = {lim.max_speed:g} m/s")
        return why


def freeze_diverged(y: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
    """Non-finite motor values set to zero; and which robots had any (``[B]`` bool)."""
    bad = (~torch.isfinite(y).all(dim=-1)).cpu().numpy()
    return torch.where(torch.isfinite(y), y, torch.zeros_like(y)), bad
