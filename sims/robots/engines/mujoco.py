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
from concurrent.futures import ThreadPoolExecutor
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
    "default_integrator",
    "WHEEL_KV",
    "armband_mjcf",
    "twowheeled_mjcf",
    "arena_xml",
    "machine_cores",
    "require_mujoco",
    "gl_backend",
]

INSTALL_HINT = "the MuJoCo robots need the optional extra: pip install gso-torch[mujoco]"

#: Integrators accepted by ``integrator=``.
INTEGRATORS = ("implicit", "implicitfast", "RK4", "Euler")


def default_integrator(description: ArmbandDescription | TwoWheeledDescription) -> str:
    """MuJoCo's integrator where ``integrator=None``.

    ARMBAND: ``implicitfast``. At the default 0.00125-s step it meets every target of
    docs/fidelity.md section 5 on the same seeds as ``implicit`` and the two where ``implicit``
    sat at or past its bound (the fast mode's two directions 0.2-1 % apart, against 19-21 %; every
    reversal within 120 s), for about 40 % less CPU per ``mj_step``. TWOWHEELED: ``implicit``
    (under ``implicitfast`` its wheel-speed sensor swings +-0.035 around a constant command,
    tests/test_robots.py).
    """
    return "implicitfast" if isinstance(description, ArmbandDescription) else "implicit"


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


def offscreen_frame(mj: ModuleType, model: Any, data: Any, renderers: dict[tuple[int, int], Any],
                    lookat: np.ndarray, distance: float, width: int, height: int, yaw: float,
                    pitch: float) -> np.ndarray | None:
    """An RGB frame [H, W, 3] of ``data`` from ``mujoco.Renderer`` (one per size, kept in
    ``renderers``), the camera at ``lookat`` in the data's own frame, with PyBullet's yaw and pitch
    (degrees; yaw 0 looks along +y); None on any GL failure (the robot then draws its poses)."""
    try:
        key = (int(width), int(height))
        if key not in renderers:
            renderers[key] = mj.Renderer(model, height=key[1], width=key[0])
        cam = mj.MjvCamera()
        cam.lookat[:] = lookat
        cam.distance = distance
        cam.azimuth, cam.elevation = yaw + 90.0, pitch
        renderer = renderers[key]
        renderer.update_scene(data, camera=cam)
        return np.asarray(renderer.render(), dtype=np.uint8).copy()
    except Exception:  # noqa: BLE001 - any GL failure: the caller falls back to the raster
        return None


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




#: Index rows of :meth:`Backend.links`: the next and the one after of x, y, z (mod 3), and the
#: quaternion's (w, x, y, z) as (x, y, z, w).
_NEXT, _AFTER, _XYZW = [1, 2, 0], [2, 0, 1], [1, 2, 3, 0]


def _rows(index: np.ndarray) -> slice | np.ndarray:
    """``index`` as a slice where its entries are consecutive (a slice reads a view, an index
    array a copy), else as it is."""
    index = np.asarray(index, dtype=np.intp)
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


def machine_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS reports one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


class Backend:
    """B robots of one description: one MuJoCo model of ONE robot (with its arena), B ``MjData``
    (see :class:`EngineBackend`), stepped on ``threads`` threads.

    Why separate data: one model holding B rings made each ring's ``mj_step`` 1.6× dearer than a
    ring alone (issue 28: every ring's geoms in one broad phase, one constraint system), and data
    of one model step independently, so a pool of threads can step them at once (``mj_step``
    releases the GIL). Every data's robot is built at the model's origin; the backend moves its
    readings to world coordinates by ``origins[b]`` (and the camera target back), so the outputs
    keep the :class:`EngineBackend` convention (world frame, robot b at ``origins[b]``). A robot's
    physics is then the same whatever its lane, its batch or the number of threads: robot b of a
    batch is, bit for bit, the same robot alone in lane b, and the results do not depend on
    ``threads``.

    Why a thread pool rather than ``mujoco.rollout``: ``rollout`` takes every robot's state in and
    hands it out at each call, on data per thread rather than per robot, so each state must be set
    back into its robot's data for the kinematics and the reads, and the solver's warm start must
    travel too for the trajectory to stay the one ``mj_step`` on one data gives. Measured
    (``python -m benchmarks.mujoco_step rollout 16``: ARMBAND m = 13, B = 16, 2 threads, the same
    reads) at load 19 on 2 cores: 3551 (pool) against 2871 µs per robot-step, which that load
    cannot tell apart; the pool keeps each robot's trajectory in its own data and steps and reads
    it in the same worker (docs/performance.md, "Every core in one run").

    The model is compiled on first use; :meth:`build` restores each data's initial configuration
    (``mj_resetData``), which is the state a rebuild would give. After every change of state the
    robots' readings (joints, link poses and velocities) are gathered into [B, ...] arrays.
    """

    def __init__(self, world: World) -> None:
        description, integrator = world.description, world.integrator
        integrator = default_integrator(description) if integrator is None else integrator
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        requested = world.threads  # checked by the robot (sims.robots.base)
        self.mujoco = require_mujoco()
        self.description = description
        self.origins = np.asarray(world.origins, dtype=np.float64)
        self.batch_size = len(self.origins)
        self.offsets = self.origins.copy()
        self.offsets[:, 2] = 0.0  # a robot's height is the model's; its lane or arena is x, y
        self.arena: ArenaSpec | None = world.arena
        self.integrator = integrator
        #: Threads stepping the batch (1: all in the calling thread).
        self.threads = min(machine_cores() if requested is None else requested, self.batch_size)
        self.render_backend: str | None = None
        self._model: Any = None
        self._datas: list[Any] = []
        self._pool: ThreadPoolExecutor | None = None
        self._renderers: dict[tuple[int, int], Any] = {}
        self._links_now: Links | None = None
        """:meth:`links` of the current state (None: not assembled since the state changed)."""
        self._views: list[tuple[np.ndarray, ...]] = []
        """Per data: its arrays that :meth:`_gather` reads (views of the data's own memory)."""
        self._ranges: list[tuple[int, int]] = []
        """:meth:`_chunks`, computed once (the batch and the threads are fixed)."""

    # ------------------------------------------------------------------ model
    def mjcf(self) -> str:
        """The MJCF text of one robot (with its arena) at the world origin."""
        d = self.description
        if isinstance(d, ArmbandDescription):
            return armband_mjcf(d, np.zeros((1, 3)), integrator=self.integrator)
        assert self.arena is not None
        return twowheeled_mjcf(d, self.arena, [(0.0, 0.0)], integrator=self.integrator)

    @property
    def model(self) -> Any:
        """The compiled ``mujoco.MjModel`` of one robot (built on first use)."""
        if self._model is None:
            mj = self.mujoco
            self._model = mj.MjModel.from_xml_string(self.mjcf())
            self._datas = [mj.MjData(self._model) for _ in range(self.batch_size)]
            self._bind()
            # the arrays of an MjData never move, so each one's views are looked up once (every
            # attribute read builds a new numpy view, a few hundred ns each, eight per read)
            self._views = [(d.qpos, d.qvel, d.xipos, d.xpos, d.xquat, d.cvel, d.subtree_com)
                           for d in self._datas]
        return self._model

    @property
    def datas(self) -> list[Any]:
        """The ``mujoco.MjData`` of each robot, [B]."""
        _ = self.model
        return self._datas

    @property
    def data(self) -> Any:
        """The ``mujoco.MjData`` of robot 0."""
        return self.datas[0]

    def _bind(self) -> None:
        mj, model = self.mujoco, self._model

        def ids(kind: Any, names: list[str]) -> np.ndarray:
            return np.array([mj.mj_name2id(model, kind, n) for n in names])

        if isinstance(self.description, ArmbandDescription):
            m = self.description.segments
            links = [f"r0_p{n}" for n in range(m)]
            joints = [f"r0_j{j}" for j in range(m)]
        else:
            links = ["r0_body", "r0_wheel0", "r0_wheel1"]
            joints = ["r0_w0", "r0_w1"]
        self._links = ids(mj.mjtObj.mjOBJ_BODY, links)[None]  # [1, L]: the same in every data
        jid = ids(mj.mjtObj.mjOBJ_JOINT, joints)[None]
        self._qadr = model.jnt_qposadr[jid]
        self._vadr = model.jnt_dofadr[jid]
        self._flat = self._links[0]
        self._root = int(model.body_rootid[self._flat[0]])
        # a link's point is its centre of mass; the ring's plate 0 (split in two halves) is read
        # at its root half's frame, the plate's centre
        self._frame_rows = np.array([0] if isinstance(self.description, ArmbandDescription) else [],
                                    dtype=np.intp)
        self._q_at, self._v_at = _rows(self._qadr[0]), _rows(self._vadr[0])
        self._links_at = _rows(self._flat)
        self._frame_links = [(int(i), int(self._flat[i])) for i in self._frame_rows]
        bsz, n_links, n_joints = self.batch_size, len(self._flat), jid.shape[1]
        self._q = np.zeros((bsz, n_joints))
        self._qd = np.zeros((bsz, n_joints))
        self._pos = np.zeros((bsz, n_links, 3))
        self._wxyz = np.zeros((bsz, n_links, 4))
        self._cvel = np.zeros((bsz, n_links, 6))
        self._com = np.zeros((bsz, 3))

    # ------------------------------------------------------------------ one robot
    def _gather(self, b: int) -> None:
        """Copy robot ``b``'s readings (kinematics already computed) into the [B, ...] arrays."""
        qpos, qvel, xipos, xpos, xquat, cvel, subtree_com = self._views[b]
        at = self._links_at
        self._q[b] = qpos[self._q_at]
        self._qd[b] = qvel[self._v_at]
        self._pos[b] = xipos[at]
        for row, body in self._frame_links:
            self._pos[b, row] = xpos[body]
        self._wxyz[b] = xquat[at]
        self._cvel[b] = cvel[at]
        self._com[b] = subtree_com[self._root]

    def _sync(self, b: int) -> None:
        """Poses and velocities of robot ``b``'s bodies at its current qpos, qvel (after
        ``mj_step`` they are those of the state before its last integration): kinematics only,
        no contacts; then gathered."""
        mj, m, d = self.mujoco, self._model, self._datas[b]
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_comVel(m, d)
        self._gather(b)

    def _advance(self, lo: int, hi: int, ctrl: np.ndarray | None, n: int) -> None:
        """Step robots lo … hi − 1 ``n`` physics steps (targets ``ctrl`` [B, J] or None) and read them."""
        mj, m = self.mujoco, self._model
        step, kinematics, com_pos, com_vel = mj.mj_step, mj.mj_kinematics, mj.mj_comPos, mj.mj_comVel
        for b in range(lo, hi):
            d = self._datas[b]
            if ctrl is not None:
                d.ctrl[:] = ctrl[b]
            step(m, d, nstep=n)
            kinematics(m, d)  # as _sync(b), with the functions looked up once per range
            com_pos(m, d)
            com_vel(m, d)
            self._gather(b)

    def _chunks(self) -> list[tuple[int, int]]:
        """Contiguous, nearly equal ranges of robots, one per thread."""
        if not self._ranges:
            edges = np.linspace(0, self.batch_size, self.threads + 1).round().astype(int)
            self._ranges = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)
                            if b > a]
        return self._ranges

    # ------------------------------------------------------------------ act, read
    def build(self) -> None:
        """mj_resetData, all targets 0 (the robot as built, wheels at rest), mj_forward, per data."""
        mj, m = self.mujoco, self.model
        for b, d in enumerate(self._datas):
            mj.mj_resetData(m, d)
            d.ctrl[:] = 0.0
            mj.mj_forward(m, d)
            self._gather(b)
        self._links_now = None

    def step(self, targets: np.ndarray | None, n: int) -> None:
        """Write each robot's actuator targets; MuJoCo runs the ``n`` physics steps of each data,
        the data split over the threads (the first range in the calling thread)."""
        _ = self.model
        ctrl = None if targets is None else np.asarray(targets, dtype=np.float64).reshape(self.batch_size, -1)
        chunks = self._chunks()
        if len(chunks) == 1:
            self._advance(0, self.batch_size, ctrl, n)
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="gso-mujoco")
            futures = [self._pool.submit(self._advance, lo, hi, ctrl, n) for lo, hi in chunks[1:]]
            self._advance(*chunks[0], ctrl, n)
            for f in futures:
                f.result()
        self._links_now = None

    def apply_external(self, torques: np.ndarray | None) -> None:
        """Hold external world-frame torques [B, L, 3] on the links (None: none) until changed
        (``xfrc_applied``, which MuJoCo keeps across steps; :meth:`build` clears it)."""
        tq = None if torques is None else np.asarray(torques, dtype=np.float64)
        for b, d in enumerate(self.datas):
            d.xfrc_applied[self._flat, 3:6] = 0.0 if tq is None else tq[b]

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        """qpos and qvel of the actuated joints, [B, J]."""
        _ = self.model
        return self._q.copy(), self._qd.copy()

    def links(self) -> Links:
        """Positions, orientations and velocities of the links in world coordinates, assembled for
        all B at once (once per state: the arrays are shared by every read until the state
        changes; do not modify them)."""
        if self._links_now is not None:
            return self._links_now
        _ = self.model
        pts, cvel = self._pos, self._cvel
        r = pts - self._com[:, None, :]
        w = cvel[..., :3].copy()
        # v(p) = v(ref) + ω × (p − ref), all three components at once (np.cross is slow on small
        # arrays): component i is w[i+1] r[i+2] − w[i+2] r[i+1], indices mod 3
        cross = w[..., _NEXT] * r[..., _AFTER] - w[..., _AFTER] * r[..., _NEXT]
        lin = cvel[..., 3:] + cross
        quat = self._wxyz[..., _XYZW]  # (w, x, y, z) -> (x, y, z, w)
        self._links_now = Links(pts + self.offsets[:, None, :], quat, lin, w)
        return self._links_now

    def link_velocities(self) -> np.ndarray:
        """Linear velocities [B, L, 3] of the links' points (from :meth:`links`, read once)."""
        return self.links().lin

    def scale_velocities(self, b: int, factor: float) -> None:
        """Scale robot ``b``'s free joint and hinge velocities (every dof of its data), re-read it."""
        self.datas[b].qvel[:] *= factor
        self._sync(b)
        self._links_now = None

    # ------------------------------------------------------------------ snapshot, view, close
    def save(self) -> np.ndarray:
        """The full integration state of each data (``mj_getState``), [B, size]."""
        mj = self.mujoco
        spec = mj.mjtState.mjSTATE_INTEGRATION
        buf = np.empty((self.batch_size, mj.mj_stateSize(self.model, spec)))
        for b, d in enumerate(self._datas):
            mj.mj_getState(self._model, d, buf[b], spec)
        return buf

    def restore(self, snapshot: Any) -> None:
        """``mj_setState`` + ``mj_forward`` of each data."""
        mj = self.mujoco
        snap = np.asarray(snapshot, dtype=np.float64).reshape(self.batch_size, -1)
        m = self.model
        for b, d in enumerate(self._datas):
            mj.mj_setState(m, d, snap[b], mj.mjtState.mjSTATE_INTEGRATION)
            mj.mj_forward(m, d)
            self._gather(b)
        self._links_now = None

    def _robot_at(self, target: np.ndarray) -> int:
        """The robot whose centre of mass is nearest world ``target`` (the robot's renders look
        at its own centre of mass, so this is the robot asked for)."""
        com = self.links().pos.mean(axis=1)
        return int(np.argmin(np.einsum("bk,bk->b", com - target, com - target)))

    def render(
        self, target: np.ndarray, distance: float, width: int, height: int, yaw: float, pitch: float
    ) -> np.ndarray | None:
        """``mujoco.Renderer`` (offscreen) frame of the robot at ``target`` (its data alone), or
        None where no OpenGL context can be made."""
        if self.render_backend == "raster" or gl_backend() == "none":
            self.render_backend = "raster"
            return None
        target = np.asarray(target, dtype=np.float64)
        b = self._robot_at(target)
        frame = offscreen_frame(self.mujoco, self.model, self._datas[b], self._renderers,
                                target - self.offsets[b], distance, width, height, yaw, pitch)
        self.render_backend = "raster" if frame is None else "mujoco"
        return frame if frame is None or frame.std() > 0 else None

    def look_at(self, target: np.ndarray) -> None:
        """No interactive viewer: nothing to do."""

    def close(self) -> None:
        """Stop the threads, drop renderers, model and data (idempotent)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        for r in self._renderers.values():
            try:
                r.close()
            except Exception:  # noqa: BLE001 - best effort
                pass
        self._renderers = {}
        self._model = None
        self._datas = []
        self._views = []
        self._links_now = None
