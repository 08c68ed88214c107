"""What every robot shares, in every engine: :class:`RobotState`, the checks of the physics and
wiring arguments, and :class:`BatchedRobot` (reset, step, state, snapshot, wiring, seeding, frames)
over an engine backend (:mod:`sims.robots.engines`). The generic checks are in
:mod:`sims.robots.checks`, the quaternion and camera geometry in :mod:`sims.robots.geometry`
(``quat_to_mats`` is importable from here too)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from .checks import check_float, check_int
from .description import PhysicsSpec, WiringSpec
from .engines import Links, World, backend_class
from .geometry import default_yaw, quat_to_mats, view_distance
from .io import check_motors, wire_sensors
from .raster import rasterise_poses

if TYPE_CHECKING:
    from .arena import ArenaSpec
    from .engines import Description, EngineBackend

__all__ = ["RobotState", "BatchedRobot", "CONTROL_DT", "quat_to_mats"]

#: The control step, s (100 Hz control as in the paper).
CONTROL_DT = 0.01

#: At most this many sensor-noise numbers are drawn ahead per batch: each robot's generator
#: fills the noise of up to 100 control steps in one call, the same numbers in the same order as
#: one call per step (a call per robot per step cost more than the rest of the wiring).
NOISE_AHEAD = 1 << 17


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


def check_physics_dt(physics_dt: Any, control_dt: float = CONTROL_DT) -> float:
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


def physics_spec(
    physics_dt: Any, solver_iterations: Any, ground_friction: Any = 0.8, speed_cap: Any = None
) -> PhysicsSpec:
    """Validate the engine numbers and build a :class:`PhysicsSpec`."""
    return PhysicsSpec(
        physics_dt=check_physics_dt(physics_dt),
        solver_iterations=check_int("solver_iterations", solver_iterations, 1, 1000),
        ground_friction=check_float("ground_friction", ground_friction, 0.0, 10.0),
        speed_cap=None
        if speed_cap is None
        else check_float("speed_cap", speed_cap, 0.0, 1000.0, low_open=True),
    )


class BatchedRobot:
    """B robots of one kind, stepped together in one world of ``engine``.

    Subclasses (one per robot kind) give the description, the origins of the robots' frames, the
    target map (``_targets``), the sensor map (``_sensors``) and the state from the raw link
    readings (``_state``); the engine backend does the physics.

    Frames: the backend works in world coordinates; :meth:`state` reports every position relative
    to robot b's own frame ``origins[b]``, the one place where frames are handled.

    Randomness: ``reset(seed)`` seeds robot b's noise generator with ``seed + b``, so robot b of a
    batch sees the same noise as a single robot reset with ``seed + b``.

    ``speed_cap_hits`` [B] counts, per robot, the control steps since the last reset at which the
    speed cap (``physics.speed_cap``) scaled its velocities down: where it grows every second, the
    cap, not the gait, sets the speed (docs/fidelity.md, section 3(k)).
    """

    control_dt: float = CONTROL_DT
    segment_length: float | None = None
    arena_bounds: tuple[float, float, float, float] | None = None

    def __init__(
        self,
        description: Description,
        *,
        batch_size: int,
        engine: str,
        lane_offset: int,
        lane_spacing: float,
        min_lane_spacing: float,
        gui: bool,
        integrator: str | None,
        arena: ArenaSpec | None = None,
        threads: int | None = None,
    ) -> None:
        self.batch_size = check_int("batch_size", batch_size, 1, 4096)
        if not isinstance(gui, bool):
            raise ValueError(f"gui must be a bool, got {gui!r}")
        self.lane_offset = check_int("lane_offset", lane_offset, 0, 100000)
        self.lane_spacing = check_float("lane_spacing", lane_spacing, min_lane_spacing, 1e4)
        if threads is not None:
            try:
                threads = check_int("threads", threads, 1, 1024)
            except ValueError:
                raise ValueError(f"threads must be null (one per core of the machine) or an integer "
                                 f"in [1, 1024], got {threads!r}") from None
        cls = backend_class(engine, description)
        self.engine = engine
        self.description = description
        self.physics: PhysicsSpec = description.physics
        self.wiring: WiringSpec = description.wiring
        self.n_sensors: int = description.n_sensors
        self.n_motors: int = description.n_motors
        self._origins = np.array([self._origin(self.lane_offset + b) for b in range(self.batch_size)])
        self.backend: EngineBackend = cls(
            World(description, self._origins, arena, gui=gui, integrator=integrator, threads=threads)
        )
        self.gui = bool(getattr(self.backend, "gui", False))
        self.speed_cap_hits = np.zeros(self.batch_size, dtype=np.int64)
        self._last_y = np.zeros((self.batch_size, self.n_motors))
        self._noise = np.zeros((self.batch_size, self.n_sensors))
        self._rngs: list[np.random.Generator] = []
        self._draws = np.zeros((self.batch_size, 0, self.n_sensors))
        """The noise draws U(−1, 1) drawn ahead, [B, steps, n]; ``_draw_at`` is the next step's."""
        self._draw_at = 0
        self._steps = 0

    # ------------------------------------------------------------------ kind-specific
    def _origin(self, lane: int) -> tuple[float, float, float]:
        """World position of the frame of the robot in ``lane``."""
        raise NotImplementedError

    def _targets(self, y: np.ndarray) -> np.ndarray:
        """Actuator targets [B, J] for motor values ``y`` [B, m] in [−1, 1]."""
        raise NotImplementedError

    def _sensors(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Scaled sensors [B, n] in [−1, 1] from joint angles and velocities."""
        raise NotImplementedError

    def _state(self, links: Links) -> RobotState:
        """The state from link readings already moved into each robot's frame."""
        raise NotImplementedError

    # ------------------------------------------------------------------ public API
    @property
    def origins(self) -> np.ndarray:
        """World position [B, 3] of each robot's own frame; :meth:`state` is relative to it."""
        return self._origins.copy()

    def reset(self, seed: int | None = 0) -> torch.Tensor:
        """Rebuild the world and return the first sensor values.

        Args:
            seed: Robot b's noise generator gets ``seed + b`` (None: 0).

        Returns:
            ``x``, float64 tensor [B, n].
        """
        seed = 0 if seed is None else check_int("seed", seed, 0)
        self.backend.build()
        # per robot, the control steps since the last reset at which the speed cap intervened
        self.speed_cap_hits = np.zeros(self.batch_size, dtype=np.int64)
        self._rngs = [np.random.default_rng(seed + b) for b in range(self.batch_size)]
        self._last_y = np.zeros((self.batch_size, self.n_motors))
        self._noise = np.zeros((self.batch_size, self.n_sensors))
        self._draws = np.zeros((self.batch_size, 0, self.n_sensors))
        self._draw_at = 0
        self._steps = 0
        return self._observe()

    def step(self, y: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Apply motor values ``y`` for one 10 ms control step and return the new sensor values.

        Args:
            y: [B, m] (or [m] when B = 1) in [−1, 1]; values outside are clipped.

        Returns:
            ``x``, float64 tensor [B, n].

        Raises:
            ValueError: If ``y`` has the wrong shape or contains NaN/inf.
            RuntimeError: Before the first :meth:`reset`.
        """
        if not self._rngs:
            raise RuntimeError("call reset(seed) before step(y)")
        yy = check_motors(y, self.batch_size, self.n_motors)
        self.backend.step(self._targets(yy), self.physics.substeps)
        self._cap_speed()
        if self.gui:
            self.backend.look_at(self.state().com[0] + self._origins[0])
        self._last_y = yy
        self._steps += 1
        return self._observe()

    def state(self) -> RobotState:
        """The current :class:`RobotState` of all B robots (positions in each robot's frame)."""
        raw = self.backend.links()
        return self._state(Links(raw.pos - self._origins[:, None, :], raw.quat, raw.lin, raw.ang))

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external torques on the links, e.g. a hand rolling the ring (docs/demonstration.md).

        Args:
            torques: World-frame torques, N·m, [B, L, 3] in the order of ``state().link_poses``
                (or [L, 3] when B = 1), applied through every physics step until the next call;
                None removes them. :meth:`reset` removes them too.

        Raises:
            ValueError: If ``torques`` has the wrong shape or is not finite.
        """
        if torques is None:
            self.backend.apply_external(None)
            return
        tq = np.asarray(torques, dtype=np.float64)
        n_links = self.backend.link_velocities().shape[1]
        if tq.ndim == 2 and self.batch_size == 1:
            tq = tq[None]
        if tq.shape != (self.batch_size, n_links, 3):
            raise ValueError(
                f"torques must have shape [{self.batch_size}, {n_links}, 3], got {list(tq.shape)}"
            )
        if not np.isfinite(tq).all():
            raise ValueError("torques must be finite")
        self.backend.apply_external(tq)

    def sensors(self) -> np.ndarray:
        """Raw scaled sensors [B, n] (before wiring and noise)."""
        return self._sensors(*self.backend.joints())

    def link_speeds(self) -> np.ndarray:
        """Linear speeds [B, L] of the links' centres of mass, m/s."""
        return np.linalg.norm(self.backend.link_velocities(), axis=2)

    def bare_step(self) -> None:
        """One control step of bare physics, no new commands (for benchmarks)."""
        self.backend.step(None, self.physics.substeps)

    def get_physics_state(self) -> dict:
        """Snapshot of the world (within this process) plus the wiring state."""
        return {
            "physics": self.backend.save(),
            "last_y": self._last_y.copy(),
            "noise": self._noise.copy(),
            "rngs": [r.bit_generator.state for r in self._rngs],
            "draws": self._draws.copy(),
            "draw_at": self._draw_at,
            "steps": self._steps,
        }

    def set_physics_state(self, snapshot: dict) -> None:
        """Restore a snapshot from :meth:`get_physics_state` (same process, same world)."""
        self.backend.restore(snapshot["physics"])
        self._last_y = snapshot["last_y"].copy()
        self._noise = snapshot["noise"].copy()
        for r, st in zip(self._rngs, snapshot["rngs"], strict=True):
            r.bit_generator.state = st
        self._draws = snapshot["draws"].copy()
        self._draw_at = snapshot["draw_at"]
        self._steps = snapshot["steps"]

    def render(
        self,
        b: int = 0,
        *,
        width: int = 320,
        height: int = 240,
        yaw: float | None = None,
        pitch: float = -20.0,
    ) -> np.ndarray:
        """An RGB frame [H, W, 3] uint8 of robot ``b`` in its world, camera on its centre of mass.

        The engine draws it where it can; otherwise (MuJoCo without OpenGL) the link poses are
        drawn flat (:func:`sims.robots.raster.rasterise_poses`; ``render_backend`` reads ``"raster"``).

        Raises:
            ValueError: If ``b`` is not a robot of the batch or the size is not 16 … 640 × 16 … 480.
        """
        if isinstance(b, bool) or not isinstance(b, (int, np.integer)) or not 0 <= b < self.batch_size:
            raise ValueError(f"b must be an integer in [0, {self.batch_size}), got {b!r}")
        if not (16 <= int(width) <= 640 and 16 <= int(height) <= 480):
            raise ValueError(f"width, height must be in 16…640 × 16…480, got {width} × {height}")
        st = self.state()
        yaw = default_yaw(self.description) if yaw is None else yaw
        frame = self.backend.render(
            st.com[b] + self._origins[b], view_distance(self.description), int(width), int(height),
            yaw, pitch,
        )
        if frame is None:
            self.backend.render_backend = "raster"
            return rasterise_poses(self.description, st.link_poses[b], width=width, height=height)
        return frame

    @property
    def render_backend(self) -> str | None:
        """How the last frame was drawn: the engine's name, ``"raster"``, or None (none yet)."""
        return self.backend.render_backend

    def close(self) -> None:
        """Release the engine (idempotent)."""
        self.backend.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - best effort at interpreter shutdown
            pass

    # ------------------------------------------------------------------ helpers
    def _observe(self) -> torch.Tensor:
        s = self._sensors(*self.backend.joints())
        x, self._noise = wire_sensors(s, self.wiring, self._noise, self._uniform, self._last_y)
        return x

    def _uniform(self) -> np.ndarray:
        """This step's noise draws U(−1, 1) [B, n], robot b's from its own generator (drawn
        ahead in blocks: :data:`NOISE_AHEAD`)."""
        if self._draw_at >= self._draws.shape[1]:
            n = self.n_sensors
            ahead = max(1, min(100, NOISE_AHEAD // (self.batch_size * n)))
            self._draws = np.stack([r.uniform(-1.0, 1.0, (ahead, n)) for r in self._rngs])
            self._draw_at = 0
        u = self._draws[:, self._draw_at]
        self._draw_at += 1
        return u

    def _cap_speed(self) -> None:
        """Scale a robot's velocities down where a link is faster than ``physics.speed_cap``."""
        cap = self.physics.speed_cap
        if cap is None:
            return
        lin = self.backend.link_velocities()
        sq = np.einsum("blk,blk->bl", lin, lin).max(axis=1)  # squared speeds: no sqrt per link
        if not (sq > cap * cap * (1.0 - 1e-9)).any():  # nothing near the cap (the common case)
            return
        top = np.linalg.norm(lin, axis=2).max(axis=1)
        for b in np.flatnonzero(top > cap):
            self.backend.scale_velocities(int(b), cap / float(top[b]))
            self.speed_cap_hits[b] += 1
