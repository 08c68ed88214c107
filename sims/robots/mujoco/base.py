"""Shared machinery of the batched MuJoCo robots: one model holding B robots, wiring, checks.

The wiring (efference copy + noise), the seeding (robot b's generator gets ``seed + b``) and the
input checks are the same as PyBullet's :class:`sims.robots.base.BatchedRobot`, number for number,
so the controller reads the same kind of signal from either engine.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ..base import RobotState, check_int
from ..description import PhysicsSpec, WiringSpec
from ..io import check_motors, wire_sensors
from ._engine import require_mujoco

__all__ = ["MujocoBatchedRobot", "quat_wxyz_to_xyzw"]

#: Collision bits: the world (ground, walls, boxes) collides with robots; robots never collide
#: with each other or themselves (as PyBullet multibodies without self-collision).
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 2
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """MuJoCo's quaternions (w, x, y, z) to PyBullet's order (x, y, z, w), [..., 4]."""
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


class MujocoBatchedRobot:
    """B robots of one kind in one MuJoCo model, stepped together.

    Subclasses implement ``_xml()`` (the MJCF of the whole world), ``_bind()`` (look up ids after
    compiling), ``_apply(y)`` (write ``data.ctrl`` for motor values y), ``_read_sensors()`` and
    ``_state()``. The model is compiled once per robot object; ``reset`` restores its initial
    configuration (``mj_resetData``), which is the same state a rebuild would give.

    Randomness: ``reset(seed)`` seeds robot b's noise generator with ``seed + b``.
    """

    control_dt: float = 0.01
    segment_length: float | None = None
    engine: str = "mujoco"

    def __init__(
        self,
        *,
        n_sensors: int,
        n_motors: int,
        batch_size: int,
        physics: PhysicsSpec,
        wiring: WiringSpec,
        gui: bool,
    ) -> None:
        self.batch_size = check_int("batch_size", batch_size, 1, 4096)
        if not isinstance(gui, bool):
            raise ValueError(f"gui must be a bool, got {gui!r}")
        self.mujoco = require_mujoco()
        self.n_sensors = n_sensors
        self.n_motors = n_motors
        self.physics = physics
        self.wiring = wiring
        self.gui = False  # no interactive viewer; use sims.robots.mujoco.render_frame
        self._model: Any = None
        self._data: Any = None
        self._last_y = np.zeros((self.batch_size, n_motors))
        self._noise = np.zeros((self.batch_size, n_sensors))
        self._rngs: list[np.random.Generator] = []
        self._steps = 0

    # ------------------------------------------------------------------ model
    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel`` (built on first use)."""
        if self._model is None:
            self._model = self.mujoco.MjModel.from_xml_string(self._xml())
            self._data = self.mujoco.MjData(self._model)
            self._bind()
        return self._model

    @property
    def data(self) -> Any:
        """The ``mujoco.MjData`` of the world."""
        _ = self.model
        return self._data

    def mjcf(self) -> str:
        """The MJCF text of the whole world (B robots, ground, arena)."""
        return self._xml()

    # ------------------------------------------------------------------ public API
    def reset(self, seed: int | None = 0) -> torch.Tensor:
        """Return the world to its initial configuration and the first sensor values.

        Args:
            seed: Robot b's noise generator gets ``seed + b`` (None: 0).

        Returns:
            ``x``, float64 tensor [B, n].
        """
        seed = 0 if seed is None else check_int("seed", seed, 0)
        mj = self.mujoco
        mj.mj_resetData(self.model, self._data)
        self._initial_controls()
        mj.mj_forward(self._model, self._data)
        self._rngs = [np.random.default_rng(seed + b) for b in range(self.batch_size)]
        self._last_y = np.zeros((self.batch_size, self.n_motors))
        self._noise = np.zeros((self.batch_size, self.n_sensors))
        self._steps = 0
        return self._observe()

    def step(self, y: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Apply motor values ``y`` for one 10 ms control step and return the new sensor values.

        The actuator targets are set once; MuJoCo runs the ``physics.substeps`` physics steps.

        Args:
            y: [B, m] (or [m] when B = 1) in [−1, 1]; values outside are clipped.

        Returns:
            ``x``, float64 tensor [B, n].

        Raises:
            ValueError: If ``y`` has the wrong shape or contains NaN/inf.
        """
        if not self._rngs:
            raise RuntimeError("call reset(seed) before step(y)")
        yy = self._check_motors(y)
        self._apply(yy)
        self.mujoco.mj_step(self._model, self._data, nstep=self.physics.substeps)
        self._after_control_step()
        self._last_y = yy
        self._steps += 1
        return self._observe()

    def state(self) -> RobotState:
        """The current :class:`~sims.robots.RobotState` of all B robots."""
        return self._state()

    def sensors(self) -> np.ndarray:
        """Raw scaled sensors [B, n] (before wiring and noise)."""
        return self._read_sensors()

    def bare_step(self) -> None:
        """One control step of bare physics (the targets stay as they are; for benchmarks)."""
        self.mujoco.mj_step(self.model, self._data, nstep=self.physics.substeps)

    def get_physics_state(self) -> dict:
        """Snapshot of the full physics state plus the wiring state."""
        mj = self.mujoco
        spec = mj.mjtState.mjSTATE_INTEGRATION
        size = mj.mj_stateSize(self.model, spec)
        buf = np.empty(size)
        mj.mj_getState(self._model, self._data, buf, spec)
        return {
            "mujoco": buf,
            "last_y": self._last_y.copy(),
            "noise": self._noise.copy(),
            "rngs": [r.bit_generator.state for r in self._rngs],
            "steps": self._steps,
        }

    def set_physics_state(self, snapshot: dict) -> None:
        """Restore a snapshot from :meth:`get_physics_state`."""
        mj = self.mujoco
        mj.mj_setState(self.model, self._data, snapshot["mujoco"], mj.mjtState.mjSTATE_INTEGRATION)
        mj.mj_forward(self._model, self._data)
        self._last_y = snapshot["last_y"].copy()
        self._noise = snapshot["noise"].copy()
        for r, st in zip(self._rngs, snapshot["rngs"], strict=True):
            r.bit_generator.state = st
        self._steps = snapshot["steps"]

    def close(self) -> None:
        """Drop the model and data (idempotent)."""
        self._model = None
        self._data = None

    # ------------------------------------------------------------------ helpers
    def _check_motors(self, y: torch.Tensor | np.ndarray) -> np.ndarray:
        return check_motors(y, self.batch_size, self.n_motors)

    def _observe(self) -> torch.Tensor:
        x, self._noise = wire_sensors(self._read_sensors(), self.wiring, self._noise, self._rngs,
                                      self._last_y)
        return x

    def _body_lin_vel(self, bodies: np.ndarray) -> np.ndarray:
        """World linear velocity of the centres of mass of ``bodies`` [k] -> [k, 3]."""
        m, d = self._model, self._data
        cvel = d.cvel[bodies]
        ref = d.subtree_com[m.body_rootid[bodies]]
        return cvel[:, 3:] + np.cross(cvel[:, :3], d.xipos[bodies] - ref)

    def _initial_controls(self) -> None:
        """Write the controls in force after reset (default: all zero)."""

    def _after_control_step(self) -> None:
        """Hook run after the physics steps of each control step (speed cap)."""

    def _xml(self) -> str:
        raise NotImplementedError

    def _bind(self) -> None:
        raise NotImplementedError

    def _apply(self, y: np.ndarray) -> None:
        raise NotImplementedError

    def _read_sensors(self) -> np.ndarray:
        raise NotImplementedError

    def _state(self) -> RobotState:
        raise NotImplementedError

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - best effort at interpreter shutdown
            pass
