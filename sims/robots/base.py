"""Shared machinery of the batched PyBullet robots: client, reset, wiring, input checks, state."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet
import torch
from pybullet_utils.bullet_client import BulletClient

from .description import PhysicsSpec, WiringSpec
from .io import check_motors, wire_sensors

__all__ = ["RobotState", "BatchedRobot", "check_int", "check_float"]


@dataclass(frozen=True)
class RobotState:
    """What the metrics need, for B robots (numpy arrays, float64).

    Positions are relative to each robot's own frame (``robot.origins[b]``: its lane, or its
    arena's centre), so every robot of a batch starts at the same coordinates and
    ``robot.arena_bounds`` applies to all of them.

    Attributes:
        com: Centre of mass, m, [B, 3].
        com_vel: Centre-of-mass velocity, m/s, [B, 3].
        v: Rolling-direction speed (ARMBAND) or forward body speed (TWOWHEELED), m/s, [B].
        omega_z: Yaw rate, rad/s, [B].
        heading: Heading of the forward direction in the x–y plane, rad, [B].
        link_poses: Pose of each link (position + quaternion xyzw), [B, L, 7].
        closure_gap: Largest distance between the two halves of the ring's closing hinge, m, [B]
            (0 for robots without a closure).
    """

    com: np.ndarray
    com_vel: np.ndarray
    v: np.ndarray
    omega_z: np.ndarray
    heading: np.ndarray
    link_poses: np.ndarray
    closure_gap: np.ndarray


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """Return ``value`` as int or raise ValueError naming ``name`` and the allowed range."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer in [{low}, {high or 'inf'}], got {value!r}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be in [{low}, {high or 'inf'}], got {value}")
    return int(value)


def check_float(
    name: str, value: Any, low: float, high: float = math.inf, *, low_open: bool = False
) -> float:
    """Return ``value`` as float or raise ValueError naming ``name`` and the allowed range."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{low}, {high}], got {value!r}") from None
    bad_low = f <= low if low_open else f < low
    if not math.isfinite(f) or bad_low or f > high:
        lo = "(" if low_open else "["
        raise ValueError(f"{name} must be in {lo}{low}, {high}], got {value!r}")
    return f


def check_physics_dt(physics_dt: Any, control_dt: float = 0.01) -> float:
    """Validate a physics step: positive and dividing the control step into whole substeps."""
    dt = check_float("physics_dt", physics_dt, 0.0, control_dt, low_open=True)
    n = control_dt / dt
    if abs(n - round(n)) > 1e-9:
        raise ValueError(
            f"physics_dt must divide control_dt={control_dt} into whole substeps, got {physics_dt}"
        )
    return dt


def check_wiring(efference_weight: Any, sensor_noise: Any, wiring: Any, noise: str) -> WiringSpec:
    """Validate the wiring arguments and build a :class:`WiringSpec`."""
    w = check_float("efference_weight", efference_weight, 0.0, 1.0)
    if w >= 1.0:
        raise ValueError(f"efference_weight must be in [0, 1), got {efference_weight}")
    s = check_float("sensor_noise", sensor_noise, 0.0, 1.0)
    if not isinstance(wiring, bool):
        raise ValueError(f"wiring must be a bool, got {wiring!r}")
    if noise not in ("coloured", "white"):
        raise ValueError(f"noise must be 'coloured' or 'white', got {noise!r}")
    return WiringSpec(enabled=wiring, efference_weight=w, noise_strength=s, noise=noise)


class BatchedRobot:
    """B robots of one kind in one PyBullet client, stepped together.

    Subclasses implement ``_build_robot(b)`` (create robot b of the batch), ``_control_substep(y)``
    (apply motor commands before one physics step), ``_read_sensors()`` ([B, n] raw sensors in
    [−1, 1]) and ``_state()``.

    Randomness: ``reset(seed)`` seeds robot b's noise generator with ``seed + b``, so robot b of a
    batch sees the same noise as a single robot reset with ``seed + b``.
    """

    control_dt: float = 0.01
    segment_length: float | None = None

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
        self.n_sensors = n_sensors
        self.n_motors = n_motors
        self.physics = physics
        self.wiring = wiring
        self.gui = gui and bool(os.environ.get("DISPLAY"))
        self._client: BulletClient | None = None
        self._last_y = np.zeros((self.batch_size, n_motors))
        self._noise = np.zeros((self.batch_size, n_sensors))
        self._rngs: list[np.random.Generator] = []
        self._steps = 0
        self._physics_steps = 0  # counts stepSimulation calls: lets subclasses cache reads

    # ------------------------------------------------------------------ client and world
    @property
    def client(self) -> BulletClient:
        """The PyBullet client (connected lazily)."""
        if self._client is None:
            mode = pybullet.GUI if self.gui else pybullet.DIRECT
            self._client = BulletClient(connection_mode=mode)
        return self._client

    def _configure_world(self) -> None:
        c = self.client
        c.resetSimulation()
        c.setGravity(0.0, 0.0, -self.physics.gravity)
        c.setPhysicsEngineParameter(
            fixedTimeStep=self.physics.physics_dt,
            numSubSteps=0,
            numSolverIterations=self.physics.solver_iterations,
            deterministicOverlappingPairs=1,
            solverResidualThreshold=0.0,
        )
        if self.gui:
            c.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 0)

    def _build_world(self) -> None:
        """Build the ground/arena and all B robots (after resetSimulation)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ public API
    def reset(self, seed: int | None = 0) -> torch.Tensor:
        """Rebuild the world (resetSimulation + build) and return the first sensor values.

        Args:
            seed: Robot b's noise generator gets ``seed + b`` (None: 0).

        Returns:
            ``x``, float64 tensor [B, n].
        """
        seed = 0 if seed is None else check_int("seed", seed, 0)
        self._configure_world()
        self._build_world()
        self._rngs = [np.random.default_rng(seed + b) for b in range(self.batch_size)]
        self._last_y = np.zeros((self.batch_size, self.n_motors))
        self._noise = np.zeros((self.batch_size, self.n_sensors))
        self._steps = 0
        self._physics_steps += 1  # invalidate cached reads of the old world
        return self._observe()

    def step(self, y: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Apply motor values ``y`` for one 10 ms control step and return the new sensor values.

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
        step_simulation = self.client.stepSimulation
        for _ in range(self.physics.substeps):
            self._control_substep(yy)
            step_simulation()
            self._physics_steps += 1
        self._after_control_step()
        if self.gui:
            self._follow_camera()
        self._last_y = yy
        self._steps += 1
        return self._observe()

    def state(self) -> RobotState:
        """The current :class:`RobotState` of all B robots."""
        return self._state()

    def sensors(self) -> np.ndarray:
        """Raw scaled sensors [B, n] (before wiring and noise)."""
        return self._read_sensors()

    def bare_step(self) -> None:
        """One control step of bare physics (stepSimulation only; for benchmarks)."""
        for _ in range(self.physics.substeps):
            self.client.stepSimulation()
            self._physics_steps += 1

    def get_physics_state(self) -> dict:
        """Snapshot (saveState) of the world within this process, plus wiring state."""
        return {
            "bullet": self.client.saveState(),
            "last_y": self._last_y.copy(),
            "noise": self._noise.copy(),
            "rngs": [r.bit_generator.state for r in self._rngs],
            "steps": self._steps,
        }

    def set_physics_state(self, snapshot: dict) -> None:
        """Restore a snapshot from :meth:`get_physics_state` (same process, same world)."""
        self.client.restoreState(stateId=snapshot["bullet"])
        self._physics_steps += 1
        self._last_y = snapshot["last_y"].copy()
        self._noise = snapshot["noise"].copy()
        for r, st in zip(self._rngs, snapshot["rngs"], strict=True):
            r.bit_generator.state = st
        self._steps = snapshot["steps"]

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:
                pass
            self._client = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - best effort at interpreter shutdown
            pass

    # ------------------------------------------------------------------ helpers
    def _check_motors(self, y: torch.Tensor | np.ndarray) -> np.ndarray:
        return check_motors(y, self.batch_size, self.n_motors)

    def _observe(self) -> torch.Tensor:
        x, self._noise = wire_sensors(self._read_sensors(), self.wiring, self._noise, self._rngs,
                                      self._last_y)
        return x

    def _follow_camera(self) -> None:
        """GUI only: keep the camera on robot 0's centre of mass."""
        com = self._state().com[0] + self.origins[0]
        cam = self.client.getDebugVisualizerCamera()
        self.client.resetDebugVisualizerCamera(cam[10], cam[8], cam[9], com.tolist())

    @property
    def origins(self) -> np.ndarray:
        """World position [B, 3] of each robot's own frame."""
        return np.zeros((self.batch_size, 3))

    def _after_control_step(self) -> None:
        """Hook run after the substeps of each control step (speed cap)."""

    def _control_substep(self, y: np.ndarray) -> None:
        raise NotImplementedError

    def _read_sensors(self) -> np.ndarray:
        raise NotImplementedError

    def _state(self) -> RobotState:
        raise NotImplementedError

    def _filter_collisions(self, body: int, n_links: int, b: int) -> None:
        """Robots of one batch never collide with each other (own bit; the ground collides all)."""
        group = 1 << (1 + b % 30)
        mask = 1 | group
        for link in range(-1, n_links):
            self.client.setCollisionFilterGroupMask(body, link, group, mask)
