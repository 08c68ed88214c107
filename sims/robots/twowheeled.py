"""TWOWHEELED in PyBullet: a capsule body at axle height between two velocity-driven wheels."""

from __future__ import annotations

import math

import numpy as np
import pybullet

from .arena import ArenaSpec, arena_spec, build_arena
from .base import (
    BatchedRobot,
    RobotState,
    check_float,
    check_int,
    check_physics_dt,
    check_wiring,
)
from .description import PhysicsSpec, TwoWheeledDescription, WheelSpec, twowheeled_description

__all__ = ["TwoWheeled"]

_ALL = 0x7FFFFFFF


class TwoWheeled(BatchedRobot):
    """B TWOWHEELED robots (the reference's Nimm2), each in its own copy of the arena.

    Motors: ``ω*_i = max_speed · clip(y_i, −1, 1)`` (velocity motors, |τ| ≤ max_torque); wheel 0 is
    the left (+y) wheel. Sensors: the wheel speeds / max_speed, clipped to [−1, 1], then wired
    (default: white uniform noise ±0.05, no efference copy).

    Args:
        batch_size: B robots; with ``arena="obstacles"`` each has its own walled arena (side by
            side along x), with ``"plane"`` they stand ``lane_spacing`` apart and never collide.
        arena: ``"obstacles"`` or ``"plane"``.
        arena_size: Inner side of the walled square, m (2 … 1000).
        n_obstacles: Number of boxes (0 … 1000).
        obstacle_seed: Seed of the obstacle layout (same layout for every robot and reset).
        physics_dt: Physics step, s (0.01 / integer).
        solver_iterations: Constraint solver iterations.
        ground_friction: Coulomb friction between the ground and the wheels is
            ``wheel_friction``; this one is unused by this robot except as a default. Kept for
            symmetry with ARMBAND.
        wheel_friction: Tyre friction coefficient (combined with ground 1.0).
        body_friction: Capsule friction coefficient (combined with ground 1.0).
        max_wheel_speed: rad/s at |y| = 1.
        max_wheel_torque: N·m.
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``.
        sensor_noise: Noise strength per channel.
        noise: ``"white"`` or ``"coloured"``.
        wiring: False: bare sensors.
        lane_spacing: Robot spacing on the plane, m.
        lane_offset: Robot b of the batch sits in lane ``lane_offset + b``: a single robot with
            ``lane_offset=b`` reproduces robot b of a batch bit for bit.
        gui: Open the PyBullet GUI if a display exists.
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
        ground_friction: float = 0.8,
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
    ) -> None:
        self.arena: ArenaSpec = arena_spec(arena, arena_size, n_obstacles, obstacle_seed)
        physics = PhysicsSpec(
            physics_dt=check_physics_dt(physics_dt),
            solver_iterations=check_int("solver_iterations", solver_iterations, 1, 1000),
            ground_friction=check_float("ground_friction", ground_friction, 0.0, 10.0),
            speed_cap=None,
        )
        wheel = WheelSpec(
            friction=check_float("wheel_friction", wheel_friction, 0.0, 10.0),
            max_speed=check_float("max_wheel_speed", max_wheel_speed, 0.0, 1000.0, low_open=True),
            max_torque=check_float(
                "max_wheel_torque", max_wheel_torque, 0.0, 1000.0, low_open=True
            ),
        )
        desc = twowheeled_description(
            wiring=check_wiring(efference_weight, sensor_noise, wiring, noise),
            physics=physics,
            body_friction=check_float("body_friction", body_friction, 0.0, 10.0),
            wheel=wheel,
        )
        self.lane_offset = check_int("lane_offset", lane_offset, 0, 100000)
        self.lane_spacing = check_float("lane_spacing", lane_spacing, 1.5, 1e4)
        super().__init__(
            n_sensors=2,
            n_motors=2,
            batch_size=batch_size,
            physics=physics,
            wiring=desc.wiring,
            gui=gui,
        )
        self.description: TwoWheeledDescription = desc
        self.segment_length = None
        self.arena_bounds = self.arena.bounds
        self._bodies: list[int] = []
        self._offsets: list[tuple[float, float]] = []
        self._wheels = [0, 1]

    @property
    def origins(self) -> np.ndarray:
        """World position [B, 3] of each robot's arena centre; ``state()`` is relative to it."""
        out = np.zeros((self.batch_size, 3))
        out[:, :2] = [self.robot_offset(b) for b in range(self.batch_size)]
        return out

    def robot_offset(self, b: int) -> tuple[float, float]:
        """World (x, y) of robot b's start point (its arena's centre)."""
        b = self.lane_offset + b
        if self.arena.kind == "plane":
            return (0.0, b * self.lane_spacing)
        return (b * (self.arena.size + 2 * self.arena.wall_thickness + 2.0), 0.0)

    # ------------------------------------------------------------------ build
    def _build_world(self) -> None:
        c = self.client
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        ground = c.createMultiBody(0.0, plane)
        c.changeDynamics(ground, -1, lateralFriction=1.0)
        c.setCollisionFilterGroupMask(ground, -1, 1, _ALL)
        self._offsets = [self.robot_offset(b) for b in range(self.batch_size)]
        for off in self._offsets:
            build_arena(c, self.arena, off)
        self._bodies = [self._build_robot(b) for b in range(self.batch_size)]
        if self.gui:
            c.resetDebugVisualizerCamera(6.0, 0.0, -50.0, [0.0, 0.0, 0.0])

    def _build_robot(self, b: int) -> int:
        c = self.client
        d = self.description
        w = d.wheel
        along_x = c.getQuaternionFromEuler([0.0, math.pi / 2, 0.0])
        along_y = c.getQuaternionFromEuler([math.pi / 2, 0.0, 0.0])
        body_col = c.createCollisionShape(
            pybullet.GEOM_CAPSULE,
            radius=d.body_radius,
            height=d.body_length,
            collisionFramePosition=[0.0, 0.0, d.body_lift],
            collisionFrameOrientation=along_x,
        )
        body_vis = c.createVisualShape(
            pybullet.GEOM_CAPSULE,
            radius=d.body_radius,
            length=d.body_length,
            visualFramePosition=[0.0, 0.0, d.body_lift],
            visualFrameOrientation=along_x,
            rgbaColor=[0.2, 0.5, 0.9, 1.0],
        )
        wheel_col = c.createCollisionShape(
            pybullet.GEOM_CYLINDER,
            radius=w.radius,
            height=w.width,
            collisionFrameOrientation=along_y,
        )
        wheel_vis = c.createVisualShape(
            pybullet.GEOM_CYLINDER,
            radius=w.radius,
            length=w.width,
            visualFrameOrientation=along_y,
            rgbaColor=[0.15, 0.15, 0.15, 1.0],
        )
        ox, oy = self._offsets[b]
        body = c.createMultiBody(
            baseMass=d.body_mass,
            baseCollisionShapeIndex=body_col,
            baseVisualShapeIndex=body_vis,
            basePosition=[ox, oy, w.radius + 1e-3],
            baseOrientation=[0.0, 0.0, 0.0, 1.0],
            baseInertialFramePosition=[0.0, 0.0, -d.body_com_drop],
            linkMasses=[w.mass, w.mass],
            linkCollisionShapeIndices=[wheel_col, wheel_col],
            linkVisualShapeIndices=[wheel_vis, wheel_vis],
            linkPositions=[[0.0, w.offset, 0.0], [0.0, -w.offset, 0.0]],
            linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * 2,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * 2,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * 2,
            linkParentIndices=[0, 0],
            linkJointTypes=[pybullet.JOINT_REVOLUTE] * 2,
            linkJointAxis=[[0.0, 1.0, 0.0]] * 2,
        )
        # one keyword per call: several at once have put the friction on the wrong link
        c.changeDynamics(body, -1, lateralFriction=d.body_friction)
        for link in self._wheels:
            c.changeDynamics(body, link, lateralFriction=w.friction)
        for link in (-1, 0, 1):
            c.changeDynamics(body, link, linearDamping=0.0)
            c.changeDynamics(body, link, angularDamping=0.0)
        self._filter_collisions(body, 2, b)
        return body

    # ------------------------------------------------------------------ act / read
    def _control_substep(self, y: np.ndarray) -> None:
        w = self.description.wheel
        cid = self.client._client
        targets = (w.max_speed * y).tolist()
        forces = [w.max_torque, w.max_torque]
        for b, body in enumerate(self._bodies):
            pybullet.setJointMotorControlArray(
                body,
                self._wheels,
                pybullet.VELOCITY_CONTROL,
                targetVelocities=targets[b],
                forces=forces,
                physicsClientId=cid,
            )

    def _read_sensors(self) -> np.ndarray:
        out = np.empty((self.batch_size, 2))
        cid = self.client._client
        for b, body in enumerate(self._bodies):
            js = pybullet.getJointStates(body, self._wheels, physicsClientId=cid)
            out[b] = [js[0][1], js[1][1]]
        return np.clip(out / self.description.wheel.max_speed, -1.0, 1.0)

    def _state(self) -> RobotState:
        c = self.client
        d = self.description
        bsz = self.batch_size
        com = np.empty((bsz, 3))
        vel = np.empty((bsz, 3))
        v = np.empty(bsz)
        wz = np.empty(bsz)
        heading = np.empty(bsz)
        poses = np.empty((bsz, 3, 7))
        masses = np.array([d.body_mass, d.wheel.mass, d.wheel.mass])
        for b, body in enumerate(self._bodies):
            bp, bq = c.getBasePositionAndOrientation(body)
            bv, bw = c.getBaseVelocity(body)
            ls = c.getLinkStates(
                body, self._wheels, computeLinkVelocity=1, computeForwardKinematics=1
            )
            pos = np.array([bp, ls[0][0], ls[1][0]])
            lin = np.array([bv, ls[0][6], ls[1][6]])
            com[b] = masses @ pos / masses.sum()
            vel[b] = masses @ lin / masses.sum()
            rot = np.array(c.getMatrixFromQuaternion(bq)).reshape(3, 3)
            fwd = rot[:, 0]
            h = math.atan2(fwd[1], fwd[0])
            heading[b] = h
            v[b] = bv[0] * math.cos(h) + bv[1] * math.sin(h)
            wz[b] = bw[2]
            axle = np.asarray(bp) + rot[:, 2] * d.body_com_drop  # base link frame (the axle)
            poses[b, 0] = list(axle) + list(bq)
            poses[b, 1] = list(ls[0][0]) + list(ls[0][1])
            poses[b, 2] = list(ls[1][0]) + list(ls[1][1])
        org = self.origins
        com -= org
        poses[:, :, :3] -= org[:, None, :]
        return RobotState(com, vel, v, wz, heading, poses, np.zeros(bsz))
