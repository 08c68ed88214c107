"""PyBullet backend of a model-file robot (:class:`~sims.robots.modelfile.ModelDescription`).

The same URDF file the description was read from is loaded B times with ``loadURDF`` (floating
base, the file's inertias, no self-collision: PyBullet's defaults), robot b with its start centre
of mass (from its own links, the description's masses) on its lane origin ``origins[b]``, raised by the description's start ``lift``; the robots
of a batch never collide (a collision bit of their own, as in :mod:`sims.robots.engines.pybullet`).
Joints and links are mapped by name onto the description's (MuJoCo's reading of the file), so the
motor vector, the sensors and :class:`~sims.robots.engines.Links` mean the same in both engines;
a link the file joins with a fixed joint is part of its parent in MuJoCo and not read here.

Servos: the default velocity motors are switched off (force 0) and the ServoSpec law
``τ = clip(kp (θ* − θ − kd θ̇), ±max_torque)`` runs every physics step with TORQUE_CONTROL; the
file's joint limits are the hard stops. Wheels: VELOCITY_CONTROL at ``ω*`` with force
``max_torque``. Every link's friction is 1.0 on the ground's 1.0 (MuJoCo's default for a URDF),
or the ``<contact><lateral_friction>`` the file gives the link (PyBullet multiplies the two).
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import pybullet

from ..modelfile import ModelDescription
from . import Links, World
from .pybullet import ClientBackend

__all__ = ["Backend"]


def _urdf_friction(path: str) -> dict[str, float]:
    """Link name -> the ``<contact><lateral_friction value>`` a URDF declares for it."""
    import xml.etree.ElementTree as ET

    out: dict[str, float] = {}
    for link in ET.parse(path).getroot().iter("link"):
        node = link.find("contact/lateral_friction")
        if node is not None and node.get("value") is not None:
            out[str(link.get("name"))] = float(node.get("value", "1.0"))
    return out

_ALL = 0x7FFFFFFF


class Backend(ClientBackend):
    """B robots of one URDF :class:`ModelDescription` in one PyBullet client."""

    def __init__(self, world: World) -> None:
        super().__init__(world)
        d = cast(ModelDescription, world.description)
        if d.format != "urdf":
            raise ValueError(f"robot.file={d.file!r}: engine=pybullet reads URDF files only; "
                             "allowed: engine=mujoco for this file")
        self.description = d
        self.physics = d.physics
        self._external: np.ndarray | None = None
        servo = [m.kind == "servo" for m in d.motors]
        self._servo = np.flatnonzero(servo)
        self._wheel = np.flatnonzero(~np.array(servo))
        self._kp = np.array([m.kp for m in d.motors])
        self._kd = np.array([m.kd for m in d.motors])
        self._tmax = np.array([m.max_torque for m in d.motors])

    # ------------------------------------------------------------------ world
    def build(self) -> None:
        """resetSimulation, the ground, then the B robots (loadURDF each)."""
        c = self.client
        d, ph = self.description, self.physics
        c.resetSimulation()
        self._external = None
        c.setGravity(0.0, 0.0, -ph.gravity)
        c.setPhysicsEngineParameter(
            fixedTimeStep=ph.physics_dt, numSubSteps=0, numSolverIterations=ph.solver_iterations,
            deterministicOverlappingPairs=1, solverResidualThreshold=0.0,
        )
        ground = c.createMultiBody(0.0, c.createCollisionShape(pybullet.GEOM_PLANE))
        c.changeDynamics(ground, -1, lateralFriction=1.0)
        c.setCollisionFilterGroupMask(ground, -1, 1, _ALL)
        self.bodies = []
        cx, cy = d.start_com
        for b, (ox, oy, _) in enumerate(self.origins):
            try:
                body = c.loadURDF(d.file, basePosition=[ox - cx, oy - cy, d.lift],
                                  baseOrientation=[0.0, 0.0, 0.0, 1.0], useFixedBase=False,
                                  flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
            except pybullet.error as e:
                raise ValueError(f"robot.file={d.file!r}: PyBullet cannot load it ({e})") from None
            self.bodies.append(body)
            if b == 0:
                self._map(body)
            group = 1 << (1 + b % 30)
            friction = _urdf_friction(d.file)
            names = [c.getBodyInfo(body)[0].decode()] + [
                c.getJointInfo(body, j)[12].decode() for j in range(c.getNumJoints(body))]
            for link in range(-1, c.getNumJoints(body)):
                c.setCollisionFilterGroupMask(body, link, group, 1 | group)
                c.changeDynamics(body, link, lateralFriction=friction.get(names[link + 1], 1.0))
            c.setJointMotorControlArray(body, self._movable, pybullet.VELOCITY_CONTROL,
                                        forces=[0.0] * len(self._movable))
        # PyBullet's centres of mass differ from MuJoCo's reading by the links MuJoCo fuses: put
        # each robot's own start centre of mass (the description's masses) exactly on its origin
        self._steps += 1
        w = np.array(d.masses) / sum(d.masses)
        com = np.einsum("l,bli->bi", w, self.links().pos)
        for b, body in enumerate(self.bodies):
            bp, bq = c.getBasePositionAndOrientation(body)
            dx, dy = self.origins[b, :2] - com[b, :2]
            c.resetBasePositionAndOrientation(body, [bp[0] + dx, bp[1] + dy, bp[2]], bq)
        self._steps += 1

    def _map(self, body: int) -> None:
        """Joint and link indices of the description's names."""
        c, d = self.client, self.description
        joints, links = {}, {c.getBodyInfo(body)[0].decode(): -1}
        self._movable = []
        for j in range(c.getNumJoints(body)):
            info = c.getJointInfo(body, j)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
            if info[2] != pybullet.JOINT_FIXED:
                self._movable.append(j)
        missing = [m.joint for m in d.motors if m.joint not in joints] + [n for n in d.links if n not in links]
        if missing:
            raise ValueError(f"robot.file={d.file!r}: PyBullet's reading has no joint or link "
                             f"{missing[0]!r} that MuJoCo's has; allowed: engine=mujoco for this file")
        self._joints = [joints[m.joint] for m in d.motors]
        self._link_ids = [links[n] for n in d.links]
        self._child_links = [i for i in self._link_ids if i >= 0]
        self._base_in_links = -1 in self._link_ids
        info = c.getDynamicsInfo(body, -1)
        self._base_inertial = (info[3], info[4])  # the base's COM frame in its link frame

    # ------------------------------------------------------------------ act
    def step(self, targets: np.ndarray | None, n: int) -> None:
        """The servo law every physics step (wheels: velocity motors), then ``n`` steps."""
        if targets is not None and len(self._wheel):
            self._apply_wheels(targets)
        for _ in range(n):
            if targets is not None and len(self._servo):
                self._apply_servos(targets)
            if self._external is not None:
                self._apply_external()
            self.client.stepSimulation()
            self._steps += 1

    def _apply_servos(self, targets: np.ndarray) -> None:
        cid = self.client._client
        q, qd = self._joint_reads()
        s = self._servo
        tau = np.clip(self._kp[s] * (targets[:, s] - q[:, s] - self._kd[s] * qd[:, s]),
                      -self._tmax[s], self._tmax[s]).tolist()
        joints = [self._joints[i] for i in s]
        for b, body in enumerate(self.bodies):
            pybullet.setJointMotorControlArray(body, joints, pybullet.TORQUE_CONTROL, forces=tau[b],
                                               physicsClientId=cid)

    def _apply_wheels(self, targets: np.ndarray) -> None:
        cid = self.client._client
        w = self._wheel
        joints = [self._joints[i] for i in w]
        forces = self._tmax[w].tolist()
        for b, body in enumerate(self.bodies):
            pybullet.setJointMotorControlArray(body, joints, pybullet.VELOCITY_CONTROL,
                                               targetVelocities=targets[b, w].tolist(), forces=forces,
                                               physicsClientId=cid)

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external world-frame torques [B, L, 3] (applied again before every physics step)."""
        self._external = None if torques is None else np.asarray(torques, dtype=np.float64)

    def _apply_external(self) -> None:
        cid = self.client._client
        assert self._external is not None
        for body, rows in zip(self.bodies, self._external.tolist(), strict=True):
            for link, tv in zip(self._link_ids, rows, strict=True):
                pybullet.applyExternalTorque(body, link, tv, pybullet.WORLD_FRAME, physicsClientId=cid)

    # ------------------------------------------------------------------ read
    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """Angles and velocities [B, J] of the motor joints."""
        return self._joint_reads()

    def set_joints(self, q: np.ndarray) -> None:
        """Put the motor joints at angles ``q`` [B, J] (at rest)."""
        c = self.client
        for b, body in enumerate(self.bodies):
            for j, angle in zip(self._joints, q[b].tolist(), strict=True):
                c.resetJointState(body, j, angle, 0.0)
        self._steps += 1

    def links(self) -> Links:
        """Centres of mass, link-frame orientations and velocities, in the description's order."""
        c = self.client
        inv_pos, inv_orn = c.invertTransform(*self._base_inertial)
        pos, quat, lin, ang = [], [], [], []
        for body in self.bodies:
            rows: dict[int, tuple[Any, Any, Any, Any]] = {}
            if self._base_in_links:
                bp, bq = c.getBasePositionAndOrientation(body)
                bv, bw = c.getBaseVelocity(body)
                rows[-1] = (bp, c.multiplyTransforms(bp, bq, inv_pos, inv_orn)[1], bv, bw)
            if self._child_links:
                ls = c.getLinkStates(body, self._child_links, computeLinkVelocity=1,
                                     computeForwardKinematics=1)
                for i, s in zip(self._child_links, ls, strict=True):
                    rows[i] = (s[0], s[5], s[6], s[7])
            ordered = [rows[i] for i in self._link_ids]
            pos.append([r[0] for r in ordered])
            quat.append([r[1] for r in ordered])
            lin.append([r[2] for r in ordered])
            ang.append([r[3] for r in ordered])
        return Links(np.array(pos), np.array(quat), np.array(lin), np.array(ang))

    def link_velocities(self) -> np.ndarray:
        """[B, L, 3] linear velocities of the links' centres of mass."""
        return self.links().lin

    def scale_velocities(self, b: int, factor: float) -> None:
        """Scale the base twist and every joint velocity of robot ``b``."""
        c = self.client
        body = self.bodies[b]
        bv, bw = c.getBaseVelocity(body)
        c.resetBaseVelocity(body, [factor * u for u in bv], [factor * u for u in bw])
        js = c.getJointStates(body, self._movable)
        for j, s in zip(self._movable, js, strict=True):
            c.resetJointState(body, j, s[0], factor * s[1])
        self._steps += 1
