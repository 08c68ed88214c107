"""TWOWHEELED (the reference's Nimm2): a capsule body centred on the axle between two driven wheels.

Everything that is the robot lives here: argument checks, description, arena, the wheel-speed
target map and sensor map, the arena copies of a batch and the state from the raw link poses an
engine backend reads (docs/robots.md).
"""

from __future__ import annotations

import numpy as np

from .arena import ArenaSpec, arena_spec
from .base import BatchedRobot, RobotState, check_wiring, physics_spec
from .checks import check_float
from .description import TwoWheeledDescription, WheelSpec, twowheeled_description
from .engines import Links
from .geometry import quat_to_mats

__all__ = ["TwoWheeled"]


class TwoWheeled(BatchedRobot):
    """B TWOWHEELED robots, each in its own copy of the arena (they never collide).

    Motors: ``ω*_i = max_speed · clip(y_i, −1, 1)`` (velocity motors, |τ| ≤ max_torque); wheel 0 is
    the left (+y) wheel. Sensors: the wheel speeds / max_speed, clipped to [−1, 1], then wired
    (default: white uniform noise ±0.05, no efference copy). Positions are relative to the robot's
    arena centre (its start point), forward is body +x (+x of the world at the start).

    Args:
        batch_size: B robots; with ``arena="obstacles"`` each has its own walled arena (side by
            side along x), with ``"plane"`` they stand ``lane_spacing`` apart along y.
        arena: ``"obstacles"`` or ``"plane"``.
        arena_size: Inner side of the walled square, m (2 … 1000).
        n_obstacles: Number of boxes (0 … 1000).
        obstacle_seed: Seed of the obstacle layout (same layout for every robot and reset).
        physics_dt: Physics step, s (0.01 / integer).
        solver_iterations: Constraint solver iterations.
        wheel_friction: Tyre friction coefficient (the ground carries 1.0).
        body_friction: Capsule friction coefficient (the ground carries 1.0).
        max_wheel_speed: rad/s at |y| = 1.
        max_wheel_torque: N·m.
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``.
        sensor_noise: Noise strength per channel.
        noise: ``"white"`` or ``"coloured"``.
        wiring: False: bare sensors.
        lane_spacing: Robot spacing on the plane, m.
        lane_offset: Robot b of the batch sits in lane ``lane_offset + b``: a single robot with
            ``lane_offset=b`` reproduces robot b of a batch (bit for bit in PyBullet).
        gui: Open the PyBullet GUI if a display exists.
        engine: ``"pybullet"`` or ``"mujoco"`` (``pip install gso-torch[mujoco]``).
        integrator: MuJoCo's integrator (None: ``"implicit"``); PyBullet takes only None.
        threads: MuJoCo: threads stepping the batch's robots (None: one per core of the
            machine, at most B; 1: the calling thread); the results do not depend on it. PyBullet
            steps its one world in the calling thread.
    """

    def __init__(
        self,
        batch_size: int = 1,
        arena: str = "obstacles",
        arena_size: float = 10.0,
        n_obstacles: int = 15,
        obstacle_seed: int = 0,
        physics_dt: float = 0.01,
        solver_iterations: int = 50,
        wheel_friction: float = 3.0,
        body_friction: float = 0.3,
        max_wheel_speed: float = 12.0,
        max_wheel_torque: float = 5.0,
        efference_weight: float = 0.0,
        sensor_noise: float = 0.05,
        noise: str = "white",
        wiring: bool = True,
        lane_spacing: float = 5.0,
        lane_offset: int = 0,
        gui: bool = False,
        engine: str = "pybullet",
        integrator: str | None = None,
        threads: int | None = None,
    ) -> None:
        self.arena: ArenaSpec = arena_spec(arena, arena_size, n_obstacles, obstacle_seed)
        wheel = WheelSpec(
            friction=check_float("wheel_friction", wheel_friction, 0.0, 10.0),
            max_speed=check_float("max_wheel_speed", max_wheel_speed, 0.0, 1000.0, low_open=True),
            max_torque=check_float("max_wheel_torque", max_wheel_torque, 0.0, 1000.0, low_open=True),
        )
        desc = twowheeled_description(
            wiring=check_wiring(efference_weight, sensor_noise, wiring, noise),
            physics=physics_spec(physics_dt, solver_iterations),
            body_friction=check_float("body_friction", body_friction, 0.0, 10.0),
            wheel=wheel,
        )
        self.arena_bounds = self.arena.bounds
        super().__init__(
            desc,
            batch_size=batch_size,
            engine=engine,
            lane_offset=lane_offset,
            lane_spacing=lane_spacing,
            min_lane_spacing=1.5,
            gui=gui,
            integrator=integrator,
            arena=self.arena,
            threads=threads,
        )
        self.description: TwoWheeledDescription = desc
        self._masses = np.array([desc.body_mass, desc.wheel.mass, desc.wheel.mass])

    def _origin(self, lane: int) -> tuple[float, float, float]:
        if self.arena.kind == "plane":
            return (0.0, lane * self.lane_spacing, 0.0)
        return (lane * (self.arena.size + 2 * self.arena.wall_thickness + 2.0), 0.0, 0.0)

    def _targets(self, y: np.ndarray) -> np.ndarray:
        return self.description.wheel.max_speed * y

    def _sensors(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return np.clip(qd / self.description.wheel.max_speed, -1.0, 1.0)

    def _state(self, links: Links) -> RobotState:
        w = self._masses / self._masses.sum()
        com = np.einsum("l,bli->bi", w, links.pos)
        vel = np.einsum("l,bli->bi", w, links.lin)
        rot = quat_to_mats(links.quat[:, 0])  # the body, [B, 3, 3]
        heading = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
        base_v = links.lin[:, 0]
        v = base_v[:, 0] * np.cos(heading) + base_v[:, 1] * np.sin(heading)
        wz = links.ang[:, 0, 2].copy()
        poses = np.concatenate([links.pos, links.quat], axis=2)
        poses[:, 0, :3] += rot[:, :, 2] * self.description.body_com_drop  # the body's frame: the axle
        return RobotState(com, vel, v, wz, heading, poses, np.zeros(self.batch_size))
