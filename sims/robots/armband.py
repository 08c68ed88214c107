"""ARMBAND in PyBullet: a ring of m hinged plates, closed by two point-to-point constraints.

Build (see :mod:`sims.robots.description` for the conventions): plate 0 is the multibody's base,
plates 1 … m−1 are a chain of revolute links whose link frames sit on the hinges. The closing hinge
(joint m − 1, between plate m − 1 and plate 0) is two point-to-point constraints at the two band
edges of that hinge; its servo torque is applied as equal and opposite external torques on the two
plates. All servos are the bounded PD law of :class:`ServoSpec`, computed here every physics step and
applied with TORQUE_CONTROL (the default velocity motors are disabled with force 0).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet

from .base import (
    BatchedRobot,
    RobotState,
    check_float,
    check_int,
    check_physics_dt,
    check_wiring,
)
from .description import ArmbandDescription, PhysicsSpec, armband_description

__all__ = ["Armband", "auto_physics_dt", "STIFFNESS_STEP_LIMIT"]

_ALL = 0x7FFFFFFF

#: Largest ``kp · physics_dt²`` (N·m·s²/rad) allowed by :func:`auto_physics_dt` (docs/robots.md §3):
#: kp 36 at 0.005 s (9e-4) and kp 120 at 0.0025 s (7.5e-4) blew up in open loop; kp 27 at 0.005 s
#: (6.7e-4) rolled but blew up under chatter; 3.4e-4 and below held everything we tried.
STIFFNESS_STEP_LIMIT = 5e-4


def auto_physics_dt(description: ArmbandDescription) -> float:
    """The largest step 0.005 / 2^k (s) with ``kp · dt² ≤ STIFFNESS_STEP_LIMIT``."""
    dt = 0.005
    while description.servo_spec.kp * dt * dt > STIFFNESS_STEP_LIMIT and dt > 1e-4:
        dt /= 2.0
    return dt


def _quat_to_mats(q: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] of quaternions [..., 4] (xyzw)."""
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


class Armband(BatchedRobot):
    """B ARMBAND rings in one PyBullet world.

    Sensors (n = m): joint angles scaled by the inverse target map, clipped to [−1, 1], then wired
    (efference copy + coloured noise, see :class:`WiringSpec`). Motors (m): servo targets.

    Args:
        segments: m, number of plates (3 … 128).
        batch_size: B robots, side by side along +y (``lane_spacing`` apart; they never collide).
        physics_dt: Physics step, s (0.01 / integer). None: :func:`auto_physics_dt` (0.005 s,
            2 substeps per control step, up to m = 32; 0.0025 s up to m = 82; 0.00125 s above).
        solver_iterations: Constraint solver iterations (1 … 1000).
        ground_friction: Coulomb friction of ground and plates.
        servo_kp: PD gain at m = 13, N·m/rad (scaled by (m/13)^servo_scaling_exponent).
        servo_kd: PD derivative time constant, s.
        max_torque: Torque bound at m = 13, N·m (scaled like servo_kp).
        servo_scaling_exponent: p of the m-scaling (0 = reference, unscaled).
        speed_cap: Largest link speed, m/s, enforced after each control step (None: off).
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``, in [0, 1).
        sensor_noise: Coloured-noise strength per channel (0: none).
        wiring: False gives bare sensors (no efference copy, no noise).
        lane_spacing: Distance between neighbouring robots of a batch, m.
        lane_offset: Robot b of the batch sits in lane ``lane_offset + b``: a single robot with
            ``lane_offset=b`` reproduces robot b of a batch bit for bit.
        gui: Open the PyBullet GUI (only if a display exists); the camera follows robot 0.
    """

    def __init__(
        self,
        segments: int = 13,
        batch_size: int = 1,
        physics_dt: float | None = None,
        solver_iterations: int = 50,
        ground_friction: float = 0.8,
        servo_kp: float = 5.0,
        servo_kd: float = 0.01,
        max_torque: float = 50.0,
        servo_scaling_exponent: float = 1.5,
        speed_cap: float | None = 10.0,
        efference_weight: float = 0.75,
        sensor_noise: float = 0.05,
        wiring: bool = True,
        lane_spacing: float = 6.0,
        lane_offset: int = 0,
        gui: bool = False,
    ) -> None:
        m = check_int("segments", segments, 3, 128)
        p_exp = check_float("servo_scaling_exponent", servo_scaling_exponent, 0.0, 4.0)
        kp = check_float("servo_kp", servo_kp, 0.0, 1e4, low_open=True)
        if physics_dt is None:
            physics_dt = auto_physics_dt(
                armband_description(m, servo_kp=kp, servo_scaling_exponent=p_exp)
            )
        physics = PhysicsSpec(
            physics_dt=check_physics_dt(physics_dt),
            solver_iterations=check_int("solver_iterations", solver_iterations, 1, 1000),
            ground_friction=check_float("ground_friction", ground_friction, 0.0, 10.0),
            speed_cap=None
            if speed_cap is None
            else check_float("speed_cap", speed_cap, 0.0, 1000.0, low_open=True),
        )
        desc = armband_description(
            m,
            servo_kp=kp,
            servo_kd=check_float("servo_kd", servo_kd, 0.0, 10.0),
            max_torque=check_float("max_torque", max_torque, 0.0, 1e5, low_open=True),
            servo_scaling_exponent=p_exp,
            wiring=check_wiring(efference_weight, sensor_noise, wiring, "coloured"),
            physics=physics,
        )
        self.lane_offset = check_int("lane_offset", lane_offset, 0, 100000)
        self.lane_spacing = check_float("lane_spacing", lane_spacing, 2.0, 1e4)
        super().__init__(
            n_sensors=m,
            n_motors=m,
            batch_size=batch_size,
            physics=physics,
            wiring=desc.wiring,
            gui=gui,
        )
        self.description: ArmbandDescription = desc
        self.segments = m
        self.segment_length = desc.segment_length
        self.arena_bounds = None
        self._bodies: list[int] = []
        self._cache: tuple | None = None
        self.speed_cap_hits = 0
        self.native_stops = True
        self._joints = list(range(m - 1))
        sv = desc.servo_spec
        self._span = sv.theta_max - sv.theta_min

    # ------------------------------------------------------------------ build
    def _build_world(self) -> None:
        c = self.client
        self.speed_cap_hits = 0  # counts interventions of the speed cap since the last reset
        plane = c.createCollisionShape(pybullet.GEOM_PLANE)
        ground = c.createMultiBody(0.0, plane)
        c.changeDynamics(ground, -1, lateralFriction=1.0)  # combined = product: links carry mu
        c.setCollisionFilterGroupMask(ground, -1, 1, _ALL)
        self._bodies = [self._build_robot(b) for b in range(self.batch_size)]
        if self.gui:
            c.resetDebugVisualizerCamera(4.0, 0.0, -20.0, [0.0, 0.0, 0.5])

    def _build_robot(self, b: int) -> int:
        c = self.client
        d = self.description
        m = d.segments
        p = d.plate
        half = [p.length / 2, p.width / 2, p.thickness / 2]
        col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        vis = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.85, 0.45, 0.15, 1.0]
        )
        vis0 = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=[0.2, 0.4, 0.85, 1.0]
        )
        step = c.getQuaternionFromEuler([0.0, -2.0 * math.pi / m, 0.0])
        half_seg = d.segment_length / 2
        n = m - 1
        link_pos = [[half_seg, 0.0, 0.0]] + [[d.segment_length, 0.0, 0.0]] * (n - 1)
        body = c.createMultiBody(
            baseMass=p.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis0,
            basePosition=[0.0, (self.lane_offset + b) * self.lane_spacing, p.thickness / 2 + 1e-3],
            baseOrientation=[0.0, 0.0, 0.0, 1.0],
            linkMasses=[p.mass] * n,
            linkCollisionShapeIndices=[col] * n,
            linkVisualShapeIndices=[vis] * n,
            linkPositions=link_pos,
            linkOrientations=[step] * n,
            linkInertialFramePositions=[[half_seg, 0.0, 0.0]] * n,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkParentIndices=list(range(n)),
            linkJointTypes=[pybullet.JOINT_REVOLUTE] * n,
            linkJointAxis=[[0.0, -1.0, 0.0]] * n,
        )
        mu = self.physics.ground_friction
        for link in range(-1, n):
            c.changeDynamics(body, link, lateralFriction=mu)
            c.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0)
        c.setJointMotorControlArray(body, self._joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * n)
        if self.native_stops:
            sv = d.servo_spec
            for j in self._joints:
                c.changeDynamics(body, j, jointLowerLimit=sv.stop_low, jointUpperLimit=sv.stop_high)
        # the closing hinge: plate m-1's far edge meets plate 0's near edge, at both band edges
        for side in (-1.0, 1.0):
            cid = c.createConstraint(
                body,
                n - 1,
                body,
                -1,
                pybullet.JOINT_POINT2POINT,
                [0.0, 0.0, 0.0],
                [half_seg, side * p.width / 2, 0.0],
                [-half_seg, side * p.width / 2, 0.0],
            )
            c.changeConstraint(cid, maxForce=1e6)
        self._filter_collisions(body, n, b)
        return body

    # ------------------------------------------------------------------ read
    def _plates(self, body: int, velocity: bool) -> tuple[np.ndarray, ...]:
        """Positions [m,3], quaternions [m,4] (and linear/angular velocities) of all plates."""
        c = self.client
        bp, bq = c.getBasePositionAndOrientation(body)
        ls = c.getLinkStates(
            body, self._joints, computeLinkVelocity=int(velocity), computeForwardKinematics=1
        )
        pos = np.array([bp] + [s[0] for s in ls])
        quat = np.array([bq] + [s[1] for s in ls])
        if not velocity:
            return pos, quat
        bv, bw = c.getBaseVelocity(body)
        lin = np.array([bv] + [s[6] for s in ls])
        ang = np.array([bw] + [s[7] for s in ls])
        return pos, quat, lin, ang

    def _read_joints(self) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float, float]]]:
        """Angles and velocities [B, m] of all joints, and the closing hinges' world axes.

        All chain joints turn about the plates' common y axis, so the chain is planar by
        construction and the closing joint's angle is exactly ``−Σ θ_j`` of the m − 1 chain
        joints (wrapped to (−π, π]), its velocity ``−Σ θ̇_j``; its axis is plate 0's −y.
        Raw pybullet calls with the client id (no BulletClient wrapper): this runs every
        physics step; the result is cached until the next physics step.
        """
        if self._cache is not None and self._cache[0] == self._physics_steps:
            return self._cache[1]
        cid = self.client._client
        joints = self._joints
        bsz, m = self.batch_size, self.segments
        q = np.empty((bsz, m))
        qd = np.empty((bsz, m))
        axes = []
        for b, body in enumerate(self._bodies):
            js = pybullet.getJointStates(body, joints, physicsClientId=cid)
            q[b, :-1] = [s[0] for s in js]
            qd[b, :-1] = [s[1] for s in js]
            x, y, z, w = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)[1]
            axes.append(
                (-2.0 * (x * y - z * w), -(1.0 - 2.0 * (x * x + z * z)), -2.0 * (y * z + x * w))
            )
        closing = -q[:, :-1].sum(axis=1)
        q[:, -1] = (closing + math.pi) % (2.0 * math.pi) - math.pi
        qd[:, -1] = -qd[:, :-1].sum(axis=1)
        self._cache = (self._physics_steps, (q, qd, axes))
        return q, qd, axes

    def joint_angles(self) -> np.ndarray:
        """Joint angles [B, m], rad (θ = 0: regular polygon)."""
        return self._read_joints()[0]

    def _read_sensors(self) -> np.ndarray:
        sv = self.description.servo_spec
        q = self._read_joints()[0]
        return np.clip(2.0 * (q - sv.theta_min) / self._span - 1.0, -1.0, 1.0)

    # ------------------------------------------------------------------ act
    def servo_torques(self, q: np.ndarray, qd: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The servo law of :class:`ServoSpec` for angles ``q``, velocities ``qd``, motors ``y``."""
        sv = self.description.servo_spec
        target = (y + 1.0) * (self._span / 2.0) + sv.theta_min
        tau = np.clip(sv.kp * (target - q - sv.kd * qd), -sv.max_torque, sv.max_torque)
        low = q < sv.stop_low
        high = q > sv.stop_high
        if low.any() or high.any():
            over = np.where(low, q - sv.stop_low, 0.0) + np.where(high, q - sv.stop_high, 0.0)
            tau = tau - sv.stop_stiffness * over - np.where(low | high, sv.stop_damping * qd, 0.0)
        return tau

    def _control_substep(self, y: np.ndarray) -> None:
        cid = self.client._client
        q, qd, axes = self._read_joints()
        tau = self.servo_torques(q, qd, y)
        chain = tau[:, :-1].tolist()
        closing = tau[:, -1].tolist()
        last = self.segments - 2
        joints = self._joints
        torque = pybullet.TORQUE_CONTROL
        world = pybullet.WORLD_FRAME
        for b, body in enumerate(self._bodies):
            pybullet.setJointMotorControlArray(
                body, joints, torque, forces=chain[b], physicsClientId=cid
            )
            t, ax = closing[b], axes[b]
            tv = [t * ax[0], t * ax[1], t * ax[2]]
            pybullet.applyExternalTorque(body, -1, tv, world, physicsClientId=cid)
            pybullet.applyExternalTorque(
                body, last, [-tv[0], -tv[1], -tv[2]], world, physicsClientId=cid
            )

    @property
    def origins(self) -> np.ndarray:
        """World position [B, 3] of each robot's own frame (its lane); ``state()`` is relative."""
        lanes = self.lane_offset + np.arange(self.batch_size)
        out = np.zeros((self.batch_size, 3))
        out[:, 1] = lanes * self.lane_spacing
        return out

    def link_speeds(self) -> np.ndarray:
        """Linear speeds [B, m] of all plate centres, m/s (base plate first).

        One ``getLinkStates(computeLinkVelocity=1)`` + ``getBaseVelocity`` per robot: 17 µs per
        robot, cheaper than a vectorised kinematic formula (≈ 200 µs of numpy per call; both
        measured on B = 1 and 16).
        """
        cid = self.client._client
        out = np.empty((self.batch_size, self.segments))
        for b, body in enumerate(self._bodies):
            ls = pybullet.getLinkStates(
                body, self._joints, computeLinkVelocity=1, physicsClientId=cid
            )
            bv = pybullet.getBaseVelocity(body, physicsClientId=cid)[0]
            out[b, 0] = math.sqrt(bv[0] ** 2 + bv[1] ** 2 + bv[2] ** 2)
            out[b, 1:] = [math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2) for v in (s[6] for s in ls)]
        return out

    def _after_control_step(self) -> None:
        cap = self.physics.speed_cap
        if cap is None:
            return
        top = self.link_speeds().max(axis=1)
        over = np.flatnonzero(top > cap)
        if over.size == 0:
            return
        c = self.client
        for b in over:
            body = self._bodies[b]
            f = cap / float(top[b])
            bv, bw = c.getBaseVelocity(body)
            c.resetBaseVelocity(body, [f * u for u in bv], [f * u for u in bw])
            js = c.getJointStates(body, self._joints)
            c.resetJointStatesMultiDof(
                body, self._joints, [[s[0]] for s in js], [[f * s[1]] for s in js]
            )
            self.speed_cap_hits += 1
        self._physics_steps += 1  # velocities changed: drop cached reads

    # ------------------------------------------------------------------ state
    def _state(self) -> RobotState:
        # One getLinkStates call per robot, then the arithmetic for all B robots at once.
        reads = [self._plates(body, True) for body in self._bodies]
        pos, quat, lin, ang = (np.stack([r[k] for r in reads]) for k in range(4))  # [B, m, .]
        rot = _quat_to_mats(quat)  # [B, m, 3, 3]
        com = pos.mean(axis=1)
        vel = lin.mean(axis=1)
        axis = rot[:, :, :, 1].mean(axis=1)  # the ring axis, [B, 3]
        d = np.stack([axis[:, 1], -axis[:, 0], np.zeros(len(axis))], axis=1)
        nd = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(nd > 1e-12, d / np.maximum(nd, 1e-300), np.array([1.0, 0.0, 0.0]))
        v = self.description.roll_sign * np.einsum("bi,bi->b", vel, d)
        heading = np.arctan2(d[:, 1], d[:, 0])
        wz = ang[:, :, 2].mean(axis=1)
        poses = np.concatenate([pos, quat], axis=2)
        # closure gap: the closing hinge's two band edges, on the last and the first plate
        half_seg = self.description.segment_length / 2
        hw = self.description.plate.width / 2
        gap = np.zeros(len(pos))
        for side in (-1.0, 1.0):
            a = pos[:, -1] + rot[:, -1] @ np.array([half_seg, side * hw, 0.0])
            z = pos[:, 0] + rot[:, 0] @ np.array([-half_seg, side * hw, 0.0])
            gap = np.maximum(gap, np.linalg.norm(a - z, axis=1))
        org = self.origins
        com -= org
        poses[:, :, :3] -= org[:, None, :]
        return RobotState(com, vel, v, wz, heading, poses, gap)
