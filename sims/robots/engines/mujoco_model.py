"""MuJoCo backend of a model-file robot (:class:`~sims.robots.modelfile.ModelDescription`).

Batching: one compiled model of ONE robot and B separate ``MjData``, stepped one after another.
The copies never meet (no contact between them can exist), robot b of a batch is the same
computation as that robot alone (bit for bit), and a model needs no renaming; the price is B
``mj_step`` calls per control step instead of one, which for the small robots this is for costs
little. Each robot moves at the model's own origin; :meth:`Backend.links` reports its world pose
shifted so that its start centre of mass sits on its lane origin ``origins[b]`` (and :meth:`Backend.render` draws robot b in its own data).

The model is the file with the wiring's edits (:func:`sims.robots.modelfile.load_spec`: a free
joint on a URDF root, the start lift, a ground plane where the file has none, robot geoms colliding
only with the world). Actuators: a model's own ``position`` actuators stay as declared; every other
actuator is removed and each servo joint gets a ``position`` actuator ``kp``, ``kv = kp·kd``,
``forcerange ±max_torque`` (the ServoSpec law ``τ = clip(kp (θ* − θ − kd θ̇), ±max_torque)``, term
for term, every physics step), each wheel a ``velocity`` actuator ``kv``, ``forcerange
±max_torque``. The joint's range is its hard stop. ``mujoco`` is imported when a backend is built.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..modelfile import ModelDescription, load_spec, set_collisions
from . import Links, World
from .mujoco import INTEGRATORS, gl_backend, offscreen_frame, require_mujoco

__all__ = ["Backend", "model_of"]


def model_of(description: ModelDescription, integrator: str = "implicit") -> Any:
    """The compiled ``mujoco.MjModel`` of one robot of ``description`` (module doc)."""
    mj = require_mujoco()
    d = description
    spec = load_spec(Path(d.file), d.format, d.lift)
    own = {m.own_actuator for m in d.motors if m.own_actuator is not None}
    for act in list(spec.actuators):
        if act.name not in own:
            spec.delete(act)
    for i, m in enumerate(d.motors):
        if m.own_actuator is not None:
            continue
        act = spec.add_actuator(name=f"gso_m{i}", target=m.joint, trntype=mj.mjtTrn.mjTRN_JOINT)
        if m.kind == "servo":
            act.set_to_position(kp=m.kp, kv=m.kp * m.kd)
        else:
            act.set_to_velocity(kv=m.kp)
        act.ctrllimited = mj.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mj.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-m.max_torque, m.max_torque]
    if not d.own_ground:
        spec.worldbody.add_geom(name="gso_ground", type=mj.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1],
                                rgba=[0.55, 0.57, 0.6, 1])
    if not list(spec.lights):
        spec.worldbody.add_light(pos=[0, 0, 8], dir=[0, 0, -1], type=mj.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.option.timestep = d.physics.physics_dt
    spec.option.integrator = getattr(mj.mjtIntegrator, f"mjINT_{integrator.upper()}")
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 640, 480
    with warnings.catch_warnings():  # deprecations of attributes the file uses
        warnings.simplefilter("ignore")
        model = spec.compile()
    robot = np.array([mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, n) for n in d.links])
    set_collisions(model, robot)
    return model


class Backend:
    """B robots of one :class:`ModelDescription`, one ``MjData`` each (see :class:`EngineBackend`)."""

    def __init__(self, world: World) -> None:
        d = cast(ModelDescription, world.description)
        integrator = "implicit" if world.integrator is None else world.integrator
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        self.mujoco = require_mujoco()
        self.description = d
        self.origins = np.asarray(world.origins, dtype=np.float64)
        # world = model coordinates + shift: each robot's start centre of mass on its origin
        self._shift = self.origins - np.array([*d.start_com, 0.0])
        self.integrator = integrator
        self.render_backend: str | None = None
        self.gui = False
        self._model: Any = None
        self._datas: list[Any] = []
        self._renderers: dict[tuple[int, int], Any] = {}
        self._links_now: Links | None = None

    # ------------------------------------------------------------------ model
    @property
    def model(self) -> Any:
        """The compiled model of one robot (built on first use)."""
        if self._model is None:
            mj, d = self.mujoco, self.description
            self._model = model_of(d, self.integrator)
            m = self._model
            self._datas = [mj.MjData(m) for _ in range(len(self.origins))]
            self._bodies = np.array([mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, n) for n in d.links])
            joints = np.array([mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, x.joint) for x in d.motors])
            self._qadr = m.jnt_qposadr[joints]
            self._vadr = m.jnt_dofadr[joints]
            self._ctrl = np.array([
                mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, x.own_actuator or f"gso_m{i}")
                for i, x in enumerate(d.motors)
            ])
            self._root_of = m.body_rootid[self._bodies]
        return self._model

    # ------------------------------------------------------------------ act, read
    def build(self) -> None:
        """mj_resetData of every robot, all targets 0, mj_forward."""
        mj, m = self.mujoco, self.model
        for data in self._datas:
            mj.mj_resetData(m, data)
            data.ctrl[:] = 0.0
            mj.mj_forward(m, data)
        self._links_now = None

    def step(self, targets: np.ndarray | None, n: int) -> None:
        """Write each robot's actuator targets; MuJoCo runs its ``n`` physics steps."""
        mj, m = self.mujoco, self.model
        for b, data in enumerate(self._datas):
            if targets is not None:
                data.ctrl[self._ctrl] = targets[b]
            mj.mj_step(m, data, nstep=n)
        self._links_now = None

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external world-frame torques [B, L, 3] on the links (``xfrc_applied``)."""
        _ = self.model
        for b, data in enumerate(self._datas):
            data.xfrc_applied[self._bodies, 3:6] = 0.0 if torques is None else torques[b]

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos and qvel of the motor joints, [B, J]."""
        _ = self.model
        q = np.stack([data.qpos[self._qadr] for data in self._datas])
        qd = np.stack([data.qvel[self._vadr] for data in self._datas])
        return q, qd

    def set_joints(self, q: np.ndarray) -> None:
        """Put the motor joints at angles ``q`` [B, J] (velocities kept), then mj_forward."""
        mj, m = self.mujoco, self.model
        for b, data in enumerate(self._datas):
            data.qpos[self._qadr] = q[b]
            mj.mj_forward(m, data)
        self._links_now = None

    def links(self) -> Links:
        """Centres of mass (shifted by the lane origin), body orientations and velocities."""
        if self._links_now is not None:
            return self._links_now
        mj, m = self.mujoco, self.model
        pos, quat, lin, ang = [], [], [], []
        for b, data in enumerate(self._datas):
            mj.mj_kinematics(m, data)
            mj.mj_comPos(m, data)
            mj.mj_comVel(m, data)
            pts = data.xipos[self._bodies]
            cvel = data.cvel[self._bodies]
            w = cvel[:, :3]
            r = pts - data.subtree_com[self._root_of]
            pos.append(pts + self._shift[b])
            quat.append(data.xquat[self._bodies][:, [1, 2, 3, 0]])
            lin.append(cvel[:, 3:] + np.cross(w, r))
            ang.append(w.copy())
        self._links_now = Links(np.array(pos), np.array(quat), np.array(lin), np.array(ang))
        return self._links_now

    def link_velocities(self) -> np.ndarray:
        """Linear velocities [B, L, 3] of the links' centres of mass."""
        return self.links().lin

    def scale_velocities(self, b: int, factor: float) -> None:
        """Scale all generalised velocities of robot ``b``."""
        _ = self.model
        self._datas[b].qvel[:] *= factor
        self._links_now = None

    # ------------------------------------------------------------------ snapshot, view, close
    def save(self) -> list[np.ndarray]:
        """Each robot's integration state (``mj_getState``)."""
        mj, m = self.mujoco, self.model
        kind = mj.mjtState.mjSTATE_INTEGRATION
        out = []
        for data in self._datas:
            buf = np.empty(mj.mj_stateSize(m, kind))
            mj.mj_getState(m, data, buf, kind)
            out.append(buf)
        return out

    def restore(self, snapshot: Any) -> None:
        """``mj_setState`` + ``mj_forward`` of each robot."""
        mj, m = self.mujoco, self.model
        for data, buf in zip(self._datas, snapshot, strict=True):
            mj.mj_setState(m, data, buf, mj.mjtState.mjSTATE_INTEGRATION)
            mj.mj_forward(m, data)
        self._links_now = None

    def render(
        self, target: np.ndarray, distance: float, width: int, height: int, yaw: float, pitch: float
    ) -> np.ndarray | None:
        """Offscreen frame of the robot nearest ``target`` (its own data), or None without GL."""
        if self.render_backend == "raster" or gl_backend() == "none":
            self.render_backend = "raster"
            return None
        b = int(np.argmin(np.linalg.norm(self.origins[:, :2] - np.asarray(target)[:2], axis=1)))
        self.mujoco.mj_forward(self.model, self._datas[b])
        frame = offscreen_frame(self.mujoco, self.model, self._datas[b], self._renderers,
                                np.asarray(target) - self._shift[b], distance, width, height, yaw, pitch)
        self.render_backend = "raster" if frame is None else "mujoco"
        return frame if frame is None or frame.std() > 0 else None

    def look_at(self, target: np.ndarray) -> None:
        """No interactive viewer."""

    def close(self) -> None:
        """Drop renderers, model and data (idempotent)."""
        for r in self._renderers.values():
            try:
                r.close()
            except Exception:  # noqa: BLE001 - best effort
                pass
        self._renderers = {}
        self._model = None
        self._datas = []
        self._links_now = None
