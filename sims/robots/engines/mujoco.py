"""MuJoCo backend: the robots of :mod:`sims.robots.description` as generated MJCF, B per model.

ARMBAND: plate 0 is split across the ring into two halves. Its +x half is the root body (free
joint; its frame is plate 0's centre), plates 1 … m−1 follow as a chain of hinges, and plate 0's
−x half hangs on the last hinge (joint m − 1). A ``weld`` equality joins the two halves, which
closes the ring; every one of the m joints is a real hinge with its own servo. Servos are
``position`` actuators, ``τ = clip(kp (θ* − θ) − kp·kd θ̇, ±max_torque)``, the
:class:`~sims.robots.description.ServoSpec` law term for term; hard stops are joint ranges.

TWOWHEELED: the same body and wheels, ``velocity`` actuators ``τ = clip(kv (ω* − ω), ±max_torque)``
(a large kv reproduces PyBullet's velocity-motor constraint), arena walls and boxes as static geoms.

Friction: PyBullet multiplies the two surfaces' coefficients (the ground and arena carry 1.0, so
the robot's own coefficients act); MuJoCo takes the larger one unless a geom has a higher
``priority``: the robot's geoms get priority 1, so here too the robot's coefficients act.

``mujoco`` is imported when a backend is constructed (``pip install gso-torch[mujoco]``), never at
import of this module. See docs/mujoco.md for the integrator, solver and contact settings.
"""

from __future__ import annotations

import math
import os
import sys
from types import ModuleType
from typing import Any

import numpy as np

from ..arena import ArenaSpec, arena_boxes
from ..description import ArmbandDescription, PhysicsSpec, TwoWheeledDescription
from . import Links, World

__all__ = [
    "Backend",
    "INSTALL_HINT",
    "INTEGRATORS",
    "WHEEL_KV",
    "armband_mjcf",
    "twowheeled_mjcf",
    "arena_xml",
    "require_mujoco",
    "gl_backend",
]

INSTALL_HINT = "the MuJoCo robots need the optional extra: pip install gso-torch[mujoco]"

#: Integrators accepted by ``integrator=``.
INTEGRATORS = ("implicit", "implicitfast", "RK4", "Euler")

#: Gain of the wheels' velocity actuators, N·m·s/rad (saturation at 5 N·m for 0.1 rad/s error).
WHEEL_KV = 50.0

#: Collision bits: the world (ground, walls, boxes) collides with robots; robots never collide
#: with each other or themselves (as PyBullet multibodies without self-collision).
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 2
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1


def require_mujoco() -> ModuleType:
    """Import and return ``mujoco``, or raise ImportError with the install hint.

    Sets ``MUJOCO_GL=egl`` as a default (an existing value wins) before the first import, so the
    offscreen renderer works headless where EGL exists.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError(INSTALL_HINT) from exc
    return mujoco


def gl_backend() -> str:
    """The OpenGL platform ``mujoco`` chose when it was imported (``MUJOCO_GL``), or ``"none"``.

    MuJoCo fixes it at import; a GLFW context without a display aborts the process (no Python
    exception), so :meth:`Backend.render` only asks for one where it can exist.
    """
    gl = sys.modules.get("mujoco.rendering.classic.gl_context")
    chosen = getattr(gl, "_MUJOCO_GL", None) if gl is not None else None
    if chosen is None:
        return "none"
    if chosen in ("egl", "osmesa"):
        return chosen
    if chosen in ("", "glfw", "glx", "enable", "enabled", "on", "true", "1"):
        return "glfw" if os.environ.get("DISPLAY") else "none"
    return "none"


def _f(x: float) -> str:
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def world_header(
    physics: PhysicsSpec,
    integrator: str,
    *,
    name: str,
    extra_option: str = "",
) -> str:
    """The ``<mujoco>`` opening: compiler, options, visual defaults and the ground plane."""
    return (
        f'<mujoco model="{name}">\n'
        '  <compiler angle="radian" inertiafromgeom="auto" autolimits="true"/>\n'
        f'  <option timestep="{_f(physics.physics_dt)}" integrator="{integrator}" '
        f'iterations="{physics.solver_iterations}" gravity="0 0 {_f(-physics.gravity)}" '
        f"{extra_option}/>\n"
        '  <visual><global offwidth="640" offheight="480"/></visual>\n'
        "  <asset>\n"
        '    <texture name="grid" type="2d" builtin="checker" width="256" height="256" '
        'rgb1="0.45 0.47 0.5" rgb2="0.6 0.62 0.65"/>\n'
        '    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>\n'
        "  </asset>\n"
    )


def ground_xml(friction: float = 1.0) -> str:
    """The ground plane (world collision bits; friction 1: the robot's geoms decide)."""
    return (
        '    <light pos="0 0 8" dir="0 0 -1" directional="true"/>\n'
        f'    <geom name="ground" type="plane" size="0 0 1" material="grid" '
        f'friction="{_f(friction)} 0.005 0.0001" '
        f'contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}"/>\n'
    )


def armband_mjcf(
    description: ArmbandDescription,
    origins: np.ndarray,
    *,
    integrator: str = "implicit",
    weld_solref: tuple[float, float] | None = None,
    weld_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001),
    contact_solref: tuple[float, float] = (0.02, 1.0),
) -> str:
    """MJCF text of B ARMBAND rings (ring b's plate 0 at ``origins[b]``) on a ground plane.

    Args:
        description: The ring (geometry, masses, servo, physics).
        origins: World position [B, 3] of each ring's frame (its z is ignored).
        integrator: MuJoCo integrator.
        weld_solref: ``solref`` of the closing weld (None: timeconst 2 · physics_dt, the stiffest
            MuJoCo integrates stably, damping ratio 1).
        weld_solimp: ``solimp`` of the closing weld.
        contact_solref: ``solref`` of the plate contacts (timeconst, dampratio).

    Returns:
        The MJCF document.
    """
    d = description
    m = d.segments
    p = d.plate
    if weld_solref is None:
        weld_solref = (2.0 * d.physics.physics_dt, 1.0)
    sv = d.servo_spec
    alpha = 2.0 * math.pi / m
    step_quat = _vec(math.cos(alpha / 2), 0.0, -math.sin(alpha / 2), 0.0)  # rot_y(−2π/m), wxyz
    half_seg = d.segment_length / 2
    mu = d.physics.ground_friction
    geom_common = (
        f'friction="{_f(mu)} 0.005 0.0001" priority="1" '
        f'contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}" '
        f'solref="{_vec(*contact_solref)}"'
    )
    full = _vec(p.length / 2, p.width / 2, p.thickness / 2)
    half = _vec(p.length / 4, p.width / 2, p.thickness / 2)
    joint_common = f'type="hinge" axis="0 -1 0" range="{_vec(sv.stop_low, sv.stop_high)}"'
    parts = [world_header(d.physics, integrator, name=f"armband{m}"), "  <worldbody>\n"]
    parts.append(ground_xml())
    yaw = description.start_yaw
    start_quat = _vec(math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    for b, (x0, y0, _) in enumerate(np.asarray(origins, dtype=np.float64)):
        r = f"r{b}_"
        z0 = p.thickness / 2 + 1e-3
        parts.append(f'    <body name="{r}p0" pos="{_vec(x0, y0, z0)}" quat="{start_quat}">\n')
        parts.append(f'      <freejoint name="{r}root"/>\n')
        parts.append(
            f'      <geom name="{r}g0" type="box" size="{half}" pos="{_vec(p.length / 4, 0, 0)}" '
            f'mass="{_f(p.mass / 2)}" rgba="0.2 0.4 0.85 1" {geom_common}/>\n'
        )
        depth = 1
        for n in range(1, m):
            pos = half_seg if n == 1 else d.segment_length
            parts.append(
                f'{"  " * (depth + 2)}<body name="{r}p{n}" pos="{_vec(pos, 0, 0)}" '
                f'quat="{step_quat}">\n'
                f'{"  " * (depth + 3)}<joint name="{r}j{n - 1}" {joint_common}/>\n'
                f'{"  " * (depth + 3)}<geom name="{r}g{n}" type="box" size="{full}" '
                f'pos="{_vec(half_seg, 0, 0)}" mass="{_f(p.mass)}" rgba="0.85 0.45 0.15 1" '
                f"{geom_common}/>\n"
            )
            depth += 1
        parts.append(
            f'{"  " * (depth + 2)}<body name="{r}p0a" pos="{_vec(d.segment_length, 0, 0)}" '
            f'quat="{step_quat}">\n'
            f'{"  " * (depth + 3)}<joint name="{r}j{m - 1}" {joint_common}/>\n'
            f'{"  " * (depth + 3)}<geom name="{r}g0a" type="box" size="{half}" '
            f'pos="{_vec(half_seg - p.length / 4, 0, 0)}" mass="{_f(p.mass / 2)}" '
            f'rgba="0.2 0.4 0.85 1" {geom_common}/>\n'
        )
        for k in range(depth + 1, 0, -1):
            parts.append(f"{'  ' * (k + 1)}</body>\n")
    parts.append("  </worldbody>\n  <equality>\n")
    for b in range(len(origins)):
        parts.append(
            f'    <weld name="r{b}_closure" body1="r{b}_p0a" body2="r{b}_p0" '
            f'solref="{_vec(*weld_solref)}" solimp="{_vec(*weld_solimp)}"/>\n'
        )
    parts.append("  </equality>\n  <actuator>\n")
    kv = sv.kp * sv.kd
    for b in range(len(origins)):
        for j in range(m):
            parts.append(
                f'    <position name="r{b}_s{j}" joint="r{b}_j{j}" kp="{_f(sv.kp)}" '
                f'kv="{_f(kv)}" forcerange="{_vec(-sv.max_torque, sv.max_torque)}"/>\n'
            )
    parts.append("  </actuator>\n</mujoco>\n")
    return "".join(parts)




def arena_xml(spec: ArenaSpec, offset: tuple[float, float], prefix: str) -> str:
    """Static walls and boxes of ``spec`` centred at ``offset`` (empty for a plane)."""
    items = arena_boxes(spec, offset)
    out = []
    for i, ((px, py), (ex, ey), yaw, height) in enumerate(items):
        out.append(
            f'    <geom name="{prefix}wall{i}" type="box" size="{_vec(ex, ey, height / 2)}" '
            f'pos="{_vec(px, py, height / 2)}" euler="{_vec(0, 0, yaw)}" '
            f'friction="{_f(spec.friction)} 0.005 0.0001" rgba="0.6 0.6 0.65 1" '
            f'contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}"/>\n'
        )
    return "".join(out)


def twowheeled_mjcf(
    description: TwoWheeledDescription,
    arena: ArenaSpec,
    offsets: list[tuple[float, float]],
    *,
    integrator: str = "implicit",
    wheel_kv: float = WHEEL_KV,
) -> str:
    """MJCF of B TWOWHEELED robots, robot b (with its arena copy) centred at ``offsets[b]``."""
    d = description
    w = d.wheel
    common = f'priority="1" contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}"'
    along_x = _vec(math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
    along_y = _vec(math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    # inertia of the body: PyBullet's box approximation of the capsule's bounding box
    lx = d.body_length + 2 * d.body_radius
    ly = lz = 2 * d.body_radius
    mb = d.body_mass
    inertia = _vec(mb * (ly**2 + lz**2) / 12, mb * (lx**2 + lz**2) / 12, mb * (lx**2 + ly**2) / 12)
    parts = [world_header(d.physics, integrator, name="twowheeled"), "  <worldbody>\n"]
    parts.append(ground_xml())
    for b, (ox, oy) in enumerate(offsets):
        r = f"r{b}_"
        parts.append(arena_xml(arena, (ox, oy), f"a{b}_"))
        parts.append(
            f'    <body name="{r}body" pos="{_vec(ox, oy, w.radius + 1e-3)}">\n'
            f'      <freejoint name="{r}root"/>\n'
            f'      <inertial pos="{_vec(0, 0, -d.body_com_drop)}" mass="{_f(mb)}" '
            f'diaginertia="{inertia}"/>\n'
            f'      <geom name="{r}capsule" type="capsule" '
            f'size="{_vec(d.body_radius, d.body_length / 2)}" pos="{_vec(0, 0, d.body_lift)}" '
            f'quat="{along_x}" friction="{_f(d.body_friction)} 0.005 0.0001" '
            f'rgba="0.2 0.5 0.9 1" {common}/>\n'
        )
        for i, side in enumerate((1.0, -1.0)):
            parts.append(
                f'      <body name="{r}wheel{i}" pos="{_vec(0, side * w.offset, 0)}">\n'
                f'        <joint name="{r}w{i}" type="hinge" axis="0 1 0"/>\n'
                f'        <geom name="{r}tyre{i}" type="cylinder" '
                f'size="{_vec(w.radius, w.width / 2)}" quat="{along_y}" mass="{_f(w.mass)}" '
                f'friction="{_f(w.friction)} 0.005 0.0001" rgba="0.15 0.15 0.15 1" {common}/>\n'
                "      </body>\n"
            )
        parts.append("    </body>\n")
    parts.append("  </worldbody>\n  <actuator>\n")
    for b in range(len(offsets)):
        for i in range(2):
            parts.append(
                f'    <velocity name="r{b}_m{i}" joint="r{b}_w{i}" kv="{_f(wheel_kv)}" '
                f'forcerange="{_vec(-w.max_torque, w.max_torque)}"/>\n'
            )
    parts.append("  </actuator>\n</mujoco>\n")
    return "".join(parts)




class Backend:
    """B robots of one description in one MuJoCo model (see :class:`EngineBackend`).

    The model is compiled on first use; :meth:`build` restores its initial configuration
    (``mj_resetData``), which is the state a rebuild would give. Reads index the ``data`` arrays
    for the whole batch at once.
    """

    def __init__(self, world: World) -> None:
        description, integrator = world.description, world.integrator
        integrator = "implicit" if integrator is None else integrator
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        self.mujoco = require_mujoco()
        self.description = description
        self.origins = np.asarray(world.origins, dtype=np.float64)
        self.arena: ArenaSpec | None = world.arena
        self.integrator = integrator
        self.render_backend: str | None = None
        self._model: Any = None
        self._data: Any = None
        self._renderers: dict[tuple[int, int], Any] = {}
        self._fresh = False
        self._links_now: Links | None = None
        """:meth:`links` of the current state (None: not read since the state changed)."""

    # ------------------------------------------------------------------ model
    def mjcf(self) -> str:
        """The MJCF text of the whole world (B robots, ground, arena)."""
        d = self.description
        if isinstance(d, ArmbandDescription):
            return armband_mjcf(d, self.origins, integrator=self.integrator)
        assert self.arena is not None
        offsets = [(float(o[0]), float(o[1])) for o in self.origins]
        return twowheeled_mjcf(d, self.arena, offsets, integrator=self.integrator)

    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel`` (built on first use)."""
        if self._model is None:
            mj = self.mujoco
            self._model = mj.MjModel.from_xml_string(self.mjcf())
            self._data = mj.MjData(self._model)
            self._bind()
        return self._model

    @property
    def data(self) -> Any:
        """The ``mujoco.MjData`` of the world."""
        _ = self.model
        return self._data

    def _bind(self) -> None:
        mj, model = self.mujoco, self._model
        bsz = len(self.origins)

        def ids(kind: Any, names: list[list[str]]) -> np.ndarray:
            return np.array([[mj.mj_name2id(model, kind, n) for n in row] for row in names])

        if isinstance(self.description, ArmbandDescription):
            m = self.description.segments
            links = [[f"r{b}_p{n}" for n in range(m)] for b in range(bsz)]
            joints = [[f"r{b}_j{j}" for j in range(m)] for b in range(bsz)]
        else:
            links = [[f"r{b}_body", f"r{b}_wheel0", f"r{b}_wheel1"] for b in range(bsz)]
            joints = [[f"r{b}_w0", f"r{b}_w1"] for b in range(bsz)]
        self._links = ids(mj.mjtObj.mjOBJ_BODY, links)  # [B, L]
        jid = ids(mj.mjtObj.mjOBJ_JOINT, joints)
        self._qadr = model.jnt_qposadr[jid]
        self._vadr = model.jnt_dofadr[jid]
        # a link's point is its centre of mass; the ring's plate 0 (split in two halves) is read
        # at its root half's frame, the plate's centre
        self._at_frame = np.zeros(self._links.shape, dtype=bool)
        if isinstance(self.description, ArmbandDescription):
            self._at_frame[:, 0] = True
        self._flat = self._links.reshape(-1)
        self._frame_rows = np.flatnonzero(self._at_frame.reshape(-1))
        self._dofs = [self._subtree_dofs(int(r)) for r in self._links[:, 0]]

    def _subtree_dofs(self, root: int) -> np.ndarray:
        """Indices into qvel of all degrees of freedom of the robot rooted at body ``root``."""
        model = self._model
        bodies = np.flatnonzero(model.body_rootid == root)
        return np.concatenate(
            [model.body_dofadr[b] + np.arange(model.body_dofnum[b]) for b in bodies if model.body_dofnum[b]]
        )

    # ------------------------------------------------------------------ act, read
    def build(self) -> None:
        """mj_resetData, all targets 0 (the ring as built, wheels at rest), mj_forward."""
        mj = self.mujoco
        mj.mj_resetData(self.model, self._data)
        self._data.ctrl[:] = 0.0
        mj.mj_forward(self._model, self._data)
        self._fresh = True
        self._links_now = None

    def step(self, targets: np.ndarray | None, n: int) -> None:
        """Write the actuator targets once; MuJoCo runs the ``n`` physics steps."""
        if targets is not None:
            self.data.ctrl[:] = targets.reshape(-1)
        self.mujoco.mj_step(self.model, self._data, nstep=n)
        self._fresh = False
        self._links_now = None

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external world-frame torques [B, L, 3] on the links (None: none) until changed
        (``xfrc_applied``, which MuJoCo keeps across steps; :meth:`build` clears it)."""
        xfrc = self.data.xfrc_applied
        xfrc[self._flat, 3:6] = 0.0 if torques is None else np.asarray(torques).reshape(-1, 3)

    def _sync(self) -> None:
        """Poses and velocities of the bodies at the current qpos, qvel (after ``mj_step`` they
        are those of the state before its last integration): kinematics only, no contacts."""
        if not self._fresh:
            mj, m, d = self.mujoco, self._model, self._data
            mj.mj_kinematics(m, d)
            mj.mj_comPos(m, d)
            mj.mj_comVel(m, d)
            self._fresh = True

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos and qvel of the actuated joints, [B, J]."""
        d = self.data
        return d.qpos[self._qadr], d.qvel[self._vadr]

    def _points(self) -> tuple[np.ndarray, np.ndarray]:
        d = self.data
        self._sync()
        flat = self._flat
        pts = d.xipos[flat]
        pts[self._frame_rows] = d.xpos[flat[self._frame_rows]]
        return flat, pts

    def _velocities(self, flat: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World linear velocity at ``pts`` and angular velocity of bodies ``flat``."""
        m, d = self._model, self._data
        cvel = d.cvel[flat]
        r = pts - d.subtree_com[m.body_rootid[flat]]
        w = cvel[:, :3]
        lin = cvel[:, 3:].copy()  # v(p) = v(ref) + ω × (p − ref), np.cross is slow on small arrays
        lin[:, 0] += w[:, 1] * r[:, 2] - w[:, 2] * r[:, 1]
        lin[:, 1] += w[:, 2] * r[:, 0] - w[:, 0] * r[:, 2]
        lin[:, 2] += w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0]
        return lin, w

    def links(self) -> Links:
        """Positions, orientations and velocities of the links, read for all B at once (once per
        state: the arrays are shared by every read until the state changes; do not modify them)."""
        if self._links_now is not None:
            return self._links_now
        d = self.data
        shape = self._links.shape
        flat, pts = self._points()
        lin, ang = self._velocities(flat, pts)
        quat = d.xquat[flat][:, [1, 2, 3, 0]]  # (w, x, y, z) -> (x, y, z, w)
        self._links_now = Links(
            pts.reshape(*shape, 3), quat.reshape(*shape, 4), lin.reshape(*shape, 3),
            ang.reshape(*shape, 3),
        )
        return self._links_now

    def link_velocities(self) -> np.ndarray:
        """Linear velocities [B, L, 3] of the links' points (from :meth:`links`, read once)."""
        return self.links().lin

    def scale_velocities(self, b: int, factor: float) -> None:
        """Scale robot ``b``'s free joint and hinge velocities (then mj_forward)."""
        self.data.qvel[self._dofs[b]] *= factor
        self._fresh = False
        self._links_now = None

    # ------------------------------------------------------------------ snapshot, view, close
    def save(self) -> np.ndarray:
        """The full integration state (``mj_getState``)."""
        mj = self.mujoco
        spec = mj.mjtState.mjSTATE_INTEGRATION
        buf = np.empty(mj.mj_stateSize(self.model, spec))
        mj.mj_getState(self._model, self._data, buf, spec)
        return buf

    def restore(self, snapshot: Any) -> None:
        """``mj_setState`` + ``mj_forward``."""
        mj = self.mujoco
        mj.mj_setState(self.model, self._data, snapshot, mj.mjtState.mjSTATE_INTEGRATION)
        mj.mj_forward(self._model, self._data)
        self._fresh = True
        self._links_now = None

    def render(
        self, target: np.ndarray, distance: float, width: int, height: int, yaw: float, pitch: float
    ) -> np.ndarray | None:
        """``mujoco.Renderer`` (offscreen) frame, or None where no OpenGL context can be made."""
        if self.render_backend == "raster" or gl_backend() == "none":
            self.render_backend = "raster"
            return None
        mj = self.mujoco
        try:
            key = (int(width), int(height))
            if key not in self._renderers:
                self._renderers[key] = mj.Renderer(self.model, height=key[1], width=key[0])
            cam = mj.MjvCamera()
            cam.lookat[:] = target
            cam.distance = distance
            cam.azimuth, cam.elevation = yaw + 90.0, pitch  # PyBullet's yaw 0 looks along +y
            renderer = self._renderers[key]
            self._sync()
            renderer.update_scene(self._data, camera=cam)
            frame = np.asarray(renderer.render(), dtype=np.uint8).copy()
        except Exception:  # noqa: BLE001 - any GL failure: the robot draws the poses instead
            self.render_backend = "raster"
            return None
        self.render_backend = "mujoco"
        return frame if frame.std() > 0 else None

    def look_at(self, target: np.ndarray) -> None:
        """No interactive viewer: nothing to do."""

    def close(self) -> None:
        """Drop renderers, model and data (idempotent)."""
        for r in self._renderers.values():
            try:
                r.close()
            except Exception:  # noqa: BLE001 - best effort
                pass
        self._renderers = {}
        self._model = None
        self._data = None
        self._links_now = None
