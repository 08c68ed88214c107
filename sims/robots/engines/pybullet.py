"""PyBullet backend: builds the robots of :mod:`sims.robots.description` as multibodies.

ARMBAND: plate 0 is split across the ring into two halves, as in the MuJoCo backend. Its +x half
is the multibody's base (frame at plate 0's centre), plates 1 … m−1 follow as a chain of revolute
links whose link frames sit on the hinges, and plate 0's −x half hangs on the last hinge (joint
m − 1). A fixed constraint at plate 0's centre joins the two halves, which closes the ring; every
one of the m joints is a real revolute joint with its native limits and its own servo, so the ring
is mirror-symmetric up to the weld in the middle of plate 0. Each half carries half the plate's
mass and half its inertia about the plate's centre, so the welded plate 0 is a whole plate. The
servo law (:meth:`ServoSpec.torque`) runs every physics step with TORQUE_CONTROL (the default
velocity motors are disabled with force 0).

TWOWHEELED: a capsule base at axle height with two velocity-controlled wheel links; the arena's
walls and boxes are static bodies.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from ..arena import ArenaSpec, arena_boxes
from ..description import ArmbandDescription, TwoWheeledDescription
from . import Links, World

__all__ = ["Backend", "build_arena", "camera_image"]

_ALL = 0x7FFFFFFF


def build_arena(client: BulletClient, spec: ArenaSpec, offset: tuple[float, float]) -> list[int]:
    """Create the walls and boxes of ``spec`` centred at ``offset``; return their body ids."""
    items = arena_boxes(spec, offset)
    ids = []
    for (px, py), (ex, ey), yaw, height in items:
        he = [ex, ey, height / 2]
        col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=he)
        vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=he, rgbaColor=[0.6, 0.6, 0.65, 1])
        body = client.createMultiBody(
            0.0,
            col,
            vis,
            basePosition=[px, py, height / 2],
            baseOrientation=client.getQuaternionFromEuler([0.0, 0.0, yaw]),
        )
        client.changeDynamics(body, -1, lateralFriction=spec.friction)
        client.setCollisionFilterGroupMask(body, -1, 1, _ALL)
        ids.append(body)
    return ids


def camera_image(
    client: BulletClient,
    target: np.ndarray,
    distance: float,
    *,
    width: int = 320,
    height: int = 240,
    yaw: float = 0.0,
    pitch: float = -20.0,
) -> np.ndarray:
    """An RGB frame [H, W, 3] uint8 of ``client``'s world, looking at ``target`` (TinyRenderer)."""
    view = client.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=[float(t) for t in target],
        distance=distance,
        yaw=yaw,
        pitch=pitch,
        roll=0.0,
        upAxisIndex=2,
    )
    proj = client.computeProjectionMatrixFOV(
        fov=60.0, aspect=width / height, nearVal=0.05, farVal=100.0
    )
    _, _, rgba, _, _ = client.getCameraImage(
        width,
        height,
        viewMatrix=view,
        projectionMatrix=proj,
        renderer=pybullet.ER_TINY_RENDERER,
    )
    return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()


class ClientBackend:
    """What every PyBullet backend does with its one client: connect it lazily, snapshot, draw,
    close. Subclasses build the world and step it (see :class:`EngineBackend`)."""

    def __init__(self, world: World) -> None:
        if world.integrator is not None:
            raise ValueError(
                f"integrator is an option of engine='mujoco' only (PyBullet has one), got {world.integrator!r}"
            )
        self.origins = np.asarray(world.origins, dtype=np.float64)
        self.gui = world.gui and bool(os.environ.get("DISPLAY"))
        self.render_backend: str | None = None
        self._client: BulletClient | None = None
        self._steps = 0  # physics steps (and resets): keys the cache of joint reads
        self.bodies: list[int] = []
        self._joints: list[int] = []  # the motor joints' indices, read by _joint_reads
        self._cache: tuple[int, tuple[np.ndarray, np.ndarray]] | None = None

    @property
    def client(self) -> BulletClient:
        """The PyBullet client (connected lazily)."""
        if self._client is None:
            self._client = BulletClient(connection_mode=pybullet.GUI if self.gui else pybullet.DIRECT)
        return self._client

    def _joint_reads(self) -> tuple[np.ndarray, np.ndarray]:
        """Angles and velocities [B, J], cached until the next physics step (this runs every
        physics step)."""
        if self._cache is not None and self._cache[0] == self._steps:
            return self._cache[1]
        cid = self.client._client
        bsz, nj = len(self.bodies), len(self._joints)
        q = np.empty((bsz, nj))
        qd = np.empty((bsz, nj))
        for b, body in enumerate(self.bodies):
            js = pybullet.getJointStates(body, self._joints, physicsClientId=cid)
            q[b] = [s[0] for s in js]
            qd[b] = [s[1] for s in js]
        self._cache = (self._steps, (q, qd))
        return q, qd

    # ------------------------------------------------------------------ snapshot, view, close
    def save(self) -> int:
        """saveState id (valid in this process, for this world)."""
        return int(self.client.saveState())

    def restore(self, snapshot: Any) -> None:
        """restoreState."""
        self.client.restoreState(stateId=snapshot)
        self._steps += 1

    def render(
        self, target: np.ndarray, distance: float, width: int, height: int, yaw: float, pitch: float
    ) -> np.ndarray | None:
        """TinyRenderer frame of the world (PyBullet's yaw convention)."""
        self.render_backend = "pybullet"
        return camera_image(self.client, target, distance, width=width, height=height, yaw=yaw, pitch=pitch)

    def look_at(self, target: np.ndarray) -> None:
        """GUI only: keep the camera on ``target``."""
        if self.gui:
            cam = self.client.getDebugVisualizerCamera()
            self.client.resetDebugVisualizerCamera(cam[10], cam[8], cam[9], list(map(float, target)))

    def close(self) -> None:
        """Disconnect the client (idempotent)."""
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:
                pass
            self._client = None


class Backend(ClientBackend):
    """B robots of one description in one PyBullet client (see :class:`EngineBackend`)."""

    def __init__(self, world: World) -> None:
        super().__init__(world)
        description = world.description
        self.description = description
        self.physics = description.physics
        self.arena: ArenaSpec | None = world.arena
        self.is_ring = isinstance(description, ArmbandDescription)
        self._links: list[int] = []  # link indices read by getLinkStates (base -1 read apart)
        self._external: list[list[list[float]]] | None = None  # [B][L] world torques, or None

    # ------------------------------------------------------------------ world
    def build(self) -> None:
        """resetSimulation, then the ground, the arena copies and all B robots."""
        c = self.client
        ph = self.physics
        c.resetSimulation()
        self._external = None
        c.setGravity(0.0, 0.0, -ph.gravity)
        c.setPhysicsEngineParameter(
            fixedTimeStep=ph.physics_dt,
            numSubSteps=0,
            numSolverIterations=ph.solver_iterations,
            deterministicOverlappingPairs=1,
            solverResidualThreshold=0.0,
        )
        if self.gui:
            c.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 0)
        ground = c.createMultiBody(0.0, c.createCollisionShape(pybullet.GEOM_PLANE))
        c.changeDynamics(ground, -1, lateralFriction=1.0)  # combined = product: links carry mu
        c.setCollisionFilterGroupMask(ground, -1, 1, _ALL)
        if self.arena is not None:
            for org in self.origins:
                build_arena(c, self.arena, (float(org[0]), float(org[1])))
        make = self._ring if self.is_ring else self._twowheeled
        self.bodies = [make(b) for b in range(len(self.origins))]
        n_links = len(self._joints)
        for b, body in enumerate(self.bodies):
            group = 1 << (1 + b % 30)  # own bit: robots of a batch never collide
            for link in range(-1, n_links):
                c.setCollisionFilterGroupMask(body, link, group, 1 | group)
        self._steps += 1
        if self.gui:
            c.resetDebugVisualizerCamera(5.0, 0.0, -30.0, self.origins[0].tolist())

    def _ring(self, b: int) -> int:
        c = self.client
        d = self.description
        assert isinstance(d, ArmbandDescription)
        m, p = d.segments, d.plate
        half = [p.length / 2, p.width / 2, p.thickness / 2]
        quarter = [p.length / 4, p.width / 2, p.thickness / 2]
        half_seg = d.segment_length / 2
        # shapes sit relative to the link frame (on the hinge): a plate's centre is half a segment
        # further along the link's x; the base frame is plate 0's centre
        centre, edge = [half_seg, 0.0, 0.0], [half_seg - p.length / 4, 0.0, 0.0]
        orange, blue = [0.85, 0.45, 0.15, 1], [0.2, 0.4, 0.85, 1]
        col = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, collisionFramePosition=centre)
        vis = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=half, rgbaColor=orange, visualFramePosition=centre
        )
        # plate 0's halves: the +x half on the base, the -x half on the last hinge
        col_a = c.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=quarter, collisionFramePosition=[p.length / 4, 0.0, 0.0]
        )
        col_b = c.createCollisionShape(pybullet.GEOM_BOX, halfExtents=quarter, collisionFramePosition=edge)
        vis_a = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=quarter, rgbaColor=blue,
            visualFramePosition=[p.length / 4, 0.0, 0.0],
        )
        vis_b = c.createVisualShape(
            pybullet.GEOM_BOX, halfExtents=quarter, rgbaColor=blue, visualFramePosition=edge
        )
        step = c.getQuaternionFromEuler([0.0, -2.0 * math.pi / m, 0.0])
        n = m  # links: plates 1 … m − 1, then plate 0's −x half
        x0, y0, _ = self.origins[b]
        body = c.createMultiBody(
            baseMass=p.mass / 2,
            baseCollisionShapeIndex=col_a,
            baseVisualShapeIndex=vis_a,
            basePosition=[x0, y0, p.thickness / 2 + 1e-3],
            baseOrientation=c.getQuaternionFromEuler([0.0, 0.0, d.start_yaw]),
            linkMasses=[p.mass] * (n - 1) + [p.mass / 2],
            linkCollisionShapeIndices=[col] * (n - 1) + [col_b],
            linkVisualShapeIndices=[vis] * (n - 1) + [vis_b],
            linkPositions=[[half_seg, 0.0, 0.0]] + [[d.segment_length, 0.0, 0.0]] * (n - 1),
            linkOrientations=[step] * n,
            linkInertialFramePositions=[[half_seg, 0.0, 0.0]] * n,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkParentIndices=list(range(n)),
            linkJointTypes=[pybullet.JOINT_REVOLUTE] * n,
            linkJointAxis=[[0.0, -1.0, 0.0]] * n,
        )
        self._joints = list(range(n))
        self._links = list(range(n - 1))  # plates 1 … m − 1 (plate 0 is read at the base)
        a, w, t = p.length, p.width, p.thickness
        plate_inertia = [p.mass / 12 * (w * w + t * t), p.mass / 12 * (a * a + t * t), p.mass / 12 * (a * a + w * w)]
        half_inertia = [x / 2 for x in plate_inertia]
        c.changeDynamics(body, -1, localInertiaDiagonal=half_inertia)
        c.changeDynamics(body, n - 1, localInertiaDiagonal=half_inertia)
        sv = d.servo_spec
        for link in range(-1, n):
            c.changeDynamics(body, link, lateralFriction=d.physics.ground_friction)
            c.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0)
        for j in self._joints:
            c.changeDynamics(body, j, jointLowerLimit=sv.stop_low, jointUpperLimit=sv.stop_high)
        c.setJointMotorControlArray(body, self._joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * n)
        cid = c.createConstraint(  # the weld: plate 0's two halves, both frames at its centre
            body, n - 1, body, -1, pybullet.JOINT_FIXED, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        )
        c.changeConstraint(cid, maxForce=1e6)
        return body

    def _twowheeled(self, b: int) -> int:
        c = self.client
        d = self.description
        assert isinstance(d, TwoWheeledDescription)
        w = d.wheel
        along_x = c.getQuaternionFromEuler([0.0, math.pi / 2, 0.0])
        along_y = c.getQuaternionFromEuler([math.pi / 2, 0.0, 0.0])
        body_col = c.createCollisionShape(
            pybullet.GEOM_CAPSULE, radius=d.body_radius, height=d.body_length,
            collisionFramePosition=[0.0, 0.0, d.body_lift], collisionFrameOrientation=along_x,
        )
        body_vis = c.createVisualShape(
            pybullet.GEOM_CAPSULE, radius=d.body_radius, length=d.body_length,
            visualFramePosition=[0.0, 0.0, d.body_lift], visualFrameOrientation=along_x,
            rgbaColor=[0.2, 0.5, 0.9, 1.0],
        )
        wheel_col = c.createCollisionShape(
            pybullet.GEOM_CYLINDER, radius=w.radius, height=w.width, collisionFrameOrientation=along_y
        )
        wheel_vis = c.createVisualShape(
            pybullet.GEOM_CYLINDER, radius=w.radius, length=w.width, visualFrameOrientation=along_y,
            rgbaColor=[0.15, 0.15, 0.15, 1.0],
        )
        x0, y0, _ = self.origins[b]
        body = c.createMultiBody(
            baseMass=d.body_mass,
            baseCollisionShapeIndex=body_col,
            baseVisualShapeIndex=body_vis,
            basePosition=[x0, y0, w.radius + 1e-3],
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
        self._joints = self._links = [0, 1]
        # one keyword per call: several at once have put the friction on the wrong link
        c.changeDynamics(body, -1, lateralFriction=d.body_friction)
        for link in self._joints:
            c.changeDynamics(body, link, lateralFriction=w.friction)
        for link in (-1, 0, 1):
            c.changeDynamics(body, link, linearDamping=0.0)
            c.changeDynamics(body, link, angularDamping=0.0)
        return body

    # ------------------------------------------------------------------ act
    def step(self, targets: np.ndarray | None, n: int) -> None:
        """Servo torques (ring) every physics step, or wheel velocity targets, then ``n`` steps."""
        step_simulation = self.client.stepSimulation
        for _ in range(n):
            if targets is not None:
                (self._apply_servos if self.is_ring else self._apply_wheels)(targets)
            if self._external is not None:
                self._apply_external()
            step_simulation()
            self._steps += 1

    def _apply_servos(self, targets: np.ndarray) -> None:
        d = self.description
        assert isinstance(d, ArmbandDescription)
        cid = self.client._client
        q, qd = self._joint_reads()
        tau = d.servo_spec.torque(q, qd, targets).tolist()
        joints = self._joints
        for b, body in enumerate(self.bodies):
            pybullet.setJointMotorControlArray(
                body, joints, pybullet.TORQUE_CONTROL, forces=tau[b], physicsClientId=cid
            )

    def _apply_wheels(self, targets: np.ndarray) -> None:
        d = self.description
        assert isinstance(d, TwoWheeledDescription)
        cid = self.client._client
        speeds = targets.tolist()
        forces = [d.wheel.max_torque] * 2
        for b, body in enumerate(self.bodies):
            pybullet.setJointMotorControlArray(
                body, self._joints, pybullet.VELOCITY_CONTROL, targetVelocities=speeds[b],
                forces=forces, physicsClientId=cid,
            )

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external world-frame torques [B, L, 3] on the links (None: none) until changed.

        PyBullet clears external forces after every ``stepSimulation``, so they are applied
        again before each physics step of :meth:`step`.
        """
        self._external = None if torques is None else np.asarray(torques, dtype=np.float64).tolist()

    def _apply_external(self) -> None:
        cid = self.client._client
        links = [-1, *self._links]
        for body, rows in zip(self.bodies, self._external or [], strict=True):
            for link, tv in zip(links, rows, strict=True):
                pybullet.applyExternalTorque(body, link, tv, pybullet.WORLD_FRAME, physicsClientId=cid)

    # ------------------------------------------------------------------ read
    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """Angles and velocities [B, J] of the actuated joints (the ring's closing one last)."""
        return self._joint_reads()

    def links(self) -> Links:
        """One getLinkStates call per robot: base and links, COM positions and velocities."""
        c = self.client
        pos, quat, lin, ang = [], [], [], []
        for body in self.bodies:
            bp, bq = c.getBasePositionAndOrientation(body)
            bv, bw = c.getBaseVelocity(body)
            ls = c.getLinkStates(body, self._links, computeLinkVelocity=1, computeForwardKinematics=1)
            pos.append([bp] + [s[0] for s in ls])
            quat.append([bq] + [s[1] for s in ls])
            lin.append([bv] + [s[6] for s in ls])
            ang.append([bw] + [s[7] for s in ls])
        return Links(np.array(pos), np.array(quat), np.array(lin), np.array(ang))

    def link_velocities(self) -> np.ndarray:
        """[B, L, 3]: one getLinkStates(computeLinkVelocity=1) + getBaseVelocity per robot."""
        cid = self.client._client
        out = []
        for body in self.bodies:
            ls = pybullet.getLinkStates(body, self._links, computeLinkVelocity=1, physicsClientId=cid)
            bv = pybullet.getBaseVelocity(body, physicsClientId=cid)[0]
            out.append([bv] + [s[6] for s in ls])
        return np.array(out)

    def scale_velocities(self, b: int, factor: float) -> None:
        """Scale the base twist and all joint velocities of robot ``b``."""
        c = self.client
        body = self.bodies[b]
        bv, bw = c.getBaseVelocity(body)
        c.resetBaseVelocity(body, [factor * u for u in bv], [factor * u for u in bw])
        js = c.getJointStates(body, self._joints)
        c.resetJointStatesMultiDof(body, self._joints, [[s[0]] for s in js], [[factor * s[1]] for s in js])
        self._steps += 1  # velocities changed: drop cached reads
