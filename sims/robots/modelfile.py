"""A robot from a model file (MJCF ``.xml`` or URDF ``.urdf``): path, format, and the engine-neutral
:class:`ModelDescription` read from it (docs/robots.md, "Your own robot").

The file is read once, with MuJoCo (which compiles both formats), into pure data: the motors, the
passive joints, the links in the order of :class:`~sims.robots.engines.Links`, the shapes the
renderers draw, the physics numbers and the wiring. Both engine backends build their worlds from
this description (:mod:`sims.robots.engines.mujoco_model`, :mod:`sims.robots.engines.pybullet_model`);
PyBullet loads the same file with its own loader and maps its joints and links by name.

What the wiring makes of a model:

- **Motors**: the joints the model's actuators drive (MJCF), or, in a file without actuators (every
  URDF), all its hinge and slide joints. A free joint and the joints no actuator drives (a planar
  model's root slides) stay passive. A limited joint is a position servo over its range (``kind``
  ``"servo"``), an unlimited hinge a velocity servo (``"wheel"``).
- **Servo law**: the ARMBAND's bounded PD law every physics step,
  ``τ = clip(kp (θ* − θ − kd θ̇), ±max_torque)``, ``θ* = lo + (y + 1)(hi − lo)/2``. Defaults per
  joint (:func:`servo_defaults`): ``kp = ω_s² I``, ``kd = 2 ζ / ω_s``,
  ``max_torque = kp (hi − lo)/2 + g M r``, with ω_s = 2π · :data:`SERVO_HZ`, ζ = :data:`SERVO_DAMPING`,
  I the effective inertia of the joint (its subtree's inertia I_c about the axis, combined with the
  rest of a floating robot's, I_c I_p / (I_c + I_p)), M the subtree's mass and r its centre of
  mass's distance from the axis (a slide: masses for inertias, r = 0); where the model's own motor
  actuator bounds its force (force range, or gear × control range), max_torque is at most that.
  A model's own ``position`` actuators drive their joints as the model declares them. Wheels: ``ω* = max_speed · y``,
  ``|τ| ≤ g M_robot ρ / n_wheels`` (ρ the wheel's radius).
- **Sensors**: each motor joint's angle mapped to [−1, 1] over its range (a wheel: its speed /
  max_speed), clipped; ``sensors="angles+velocities"`` adds every motor joint's speed / max_speed.
- **Contacts**: the robot collides with the world (the ground, the model's static geoms), never
  with itself (PyBullet's ``loadURDF`` default); a file without a ground plane gets one.

``mujoco`` is imported when a file is read (``pip install gso-torch[mujoco]``).
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .description import PhysicsSpec, WiringSpec

__all__ = [
    "FORMATS",
    "ENGINE_FORMATS",
    "SENSOR_MODES",
    "SERVO_HZ",
    "SERVO_DAMPING",
    "MotorSpec",
    "ShapeSpec",
    "ModelDescription",
    "resolve_file",
    "model_format",
    "check_readable",
    "load_spec",
    "read_model",
]

#: Model formats by file suffix.
FORMATS: dict[str, str] = {".xml": "mjcf", ".mjcf": "mjcf", ".urdf": "urdf"}

#: The formats each engine reads.
ENGINE_FORMATS: dict[str, tuple[str, ...]] = {"mujoco": ("mjcf", "urdf"), "pybullet": ("urdf",)}

#: ``robot.sensors`` choices.
SENSOR_MODES = ("angles", "angles+velocities")

#: Bandwidth of the default servo, Hz: ``kp = (2π SERVO_HZ)² I``.
SERVO_HZ = 5.0

#: Damping ratio of the default servo: ``kd = 2 SERVO_DAMPING / ω_s``.
SERVO_DAMPING = 0.7

#: Robot geoms collide with the world's, never with each other (see sims.robots.engines.mujoco).
WORLD_BITS = (1, 2)
ROBOT_BITS = (2, 1)

_GRAVITY = 9.81


@dataclass(frozen=True)
class MotorSpec:
    """One motor joint.

    Attributes:
        joint: The joint's name in the file.
        kind: ``"servo"`` (limited hinge or slide: position servo) or ``"wheel"`` (unlimited hinge:
            velocity servo).
        low, high: The joint's range, rad (m for a slide); a wheel: ±max_speed, rad/s.
        own_actuator: Name of the model's own position actuator that drives it, or None (the
            wiring's servo law drives it).
        kp: Proportional gain, N·m/rad (N/m); a wheel: velocity gain, N·m·s/rad.
        kd: Derivative time constant, s (0 for a wheel).
        max_torque: Torque (force) bound, N·m (N).
        inertia: Effective inertia about the axis, kg·m² (a slide: kg), the default's I.
    """

    joint: str
    kind: str
    low: float
    high: float
    own_actuator: str | None
    kp: float
    kd: float
    max_torque: float
    inertia: float

    def target(self, y: np.ndarray) -> np.ndarray:
        """Servo: ``lo + (y + 1)(hi − lo)/2``; wheel: ``hi · y`` (rad/s)."""
        if self.kind == "wheel":
            return self.high * y
        return self.low + (y + 1.0) * (self.high - self.low) / 2.0


@dataclass(frozen=True)
class ShapeSpec:
    """One collision shape of a link, for the renderers.

    Attributes:
        link: Index of the link in the order of :class:`~sims.robots.engines.Links`.
        kind: ``"box"``, ``"sphere"``, ``"capsule"``, ``"cylinder"`` or ``"mesh"``.
        size: Box: half-extents (3); sphere: (radius,); capsule, cylinder: (radius, half-length
            along local z); mesh: its bounding box's half-extents (3), m.
        pos: Position (3) in the link frame (origin: the link's centre of mass; axes: the link's
            body frame, as ``state().link_poses``), m.
        quat: Orientation (x, y, z, w) in the link frame.
        rgba: Colour.
    """

    link: int
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class ModelDescription:
    """A robot read from a model file (pure data; SI units).

    Attributes:
        file: The file's absolute path.
        format: ``"mjcf"`` or ``"urdf"``.
        name: The model's name.
        motors: The motor joints, in the order of the motor vector y.
        passive: The joints no motor drives (names; a free joint added to a URDF root: ``"root"``).
        links: The robot's bodies (names), in the order of ``Links`` (the root first).
        masses: Each link's mass, kg.
        root_free: The root can move freely (a free joint, declared or added to a URDF).
        lift: Height the root is raised at the start so that the lowest geom clears the ground, m.
        extent: Largest horizontal distance of the robot's geoms from the root at the start, m.
        start_com: The robot's centre of mass (x, y) at the start in the model's own coordinates,
            m: the backends place each robot so that it sits on its frame's origin.
        own_ground: The file has a ground plane of its own (else the backends add one).
        sensors: One of :data:`SENSOR_MODES`.
        max_speed: Wheel speed at |y| = 1 and the speed sensors' scale, rad/s.
        shapes: The collision shapes, for the renderers.
        wiring: Sensor wiring.
        physics: Engine numbers.
    """

    #: Which backends build it (:func:`sims.robots.engines.backend_class`): the model-file ones.
    backend_kind: ClassVar[str] = "model"

    file: str
    format: str
    name: str
    motors: tuple[MotorSpec, ...]
    passive: tuple[str, ...]
    links: tuple[str, ...]
    masses: tuple[float, ...]
    root_free: bool
    lift: float
    extent: float
    own_ground: bool
    start_com: tuple[float, float] = (0.0, 0.0)
    sensors: str = "angles"
    max_speed: float = 10.0
    shapes: tuple[ShapeSpec, ...] = ()
    wiring: WiringSpec = field(default_factory=WiringSpec)
    physics: PhysicsSpec = field(default_factory=lambda: PhysicsSpec(physics_dt=0.002))

    @property
    def n_motors(self) -> int:
        """One motor per motor joint."""
        return len(self.motors)

    @property
    def n_sensors(self) -> int:
        """One per motor joint; twice that with ``sensors="angles+velocities"``."""
        return self.n_motors * (2 if self.sensors == "angles+velocities" else 1)


# --------------------------------------------------------------------------- the file


def resolve_file(file: Any) -> Path:
    """The model file's path: ``pkg://<package>/<path>`` inside an installed package, or a path
    (relative to the working directory).

    Raises:
        ValueError: One line naming robot.file when the package or the file does not exist.
    """
    if not isinstance(file, (str, Path)) or not str(file):
        raise ValueError(f"robot.file={file!r}: no model file given; allowed: an MJCF (.xml) or URDF "
                         "(.urdf) file, as pkg://<installed package>/<path> or a file path")
    text = str(file)
    if text.startswith("pkg://"):
        package, _, rest = text[len("pkg://"):].partition("/")
        try:
            found = importlib.util.find_spec(package) if package else None
        except (ImportError, ValueError):
            found = None
        if found is None or not found.submodule_search_locations:
            raise ValueError(f"robot.file={text!r}: no installed package {package!r}; allowed: "
                             "pkg://<installed package>/<path> or a file path")
        path = Path(next(iter(found.submodule_search_locations))) / rest
    else:
        path = Path(text).expanduser()
    if not path.is_file():
        raise ValueError(f"robot.file={text!r}: no such file ({path.resolve()})")
    return path.resolve()


def model_format(path: Path) -> str:
    """``"mjcf"`` or ``"urdf"`` by the suffix.

    Raises:
        ValueError: For another suffix.
    """
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ValueError(f"robot.file={str(path)!r}: unknown model format {path.suffix!r}; allowed: "
                         ".xml (MJCF) or .urdf (URDF)")
    return fmt


def check_readable(path: Path, fmt: str, engine: str) -> None:
    """Raise ValueError (one line) when ``engine`` cannot read ``fmt``."""
    if engine not in ENGINE_FORMATS:
        raise ValueError(f"engine must be one of {tuple(ENGINE_FORMATS)}, got {engine!r}")
    if fmt not in ENGINE_FORMATS[engine]:
        readers = [e for e, fs in ENGINE_FORMATS.items() if fmt in fs]
        raise ValueError(
            f"robot.file={str(path)!r}: engine={engine} cannot read {fmt.upper()} files (it reads "
            f"{', '.join(f.upper() for f in ENGINE_FORMATS[engine])}); allowed: engine="
            f"{' or '.join(readers)} for this file"
        )


def _require_mujoco() -> Any:
    from .engines.mujoco import require_mujoco

    return require_mujoco()


def load_spec(path: Path, fmt: str, lift: float = 0.0) -> Any:
    """The file as a ``mujoco.MjSpec`` with the wiring's edits: a URDF root gets a free joint (as
    PyBullet's ``loadURDF`` leaves it), the root is raised by ``lift``, robot geoms collide only
    with the world, and a ground plane is added where the file has none.

    Raises:
        ValueError: One line naming robot.file when MuJoCo cannot read the file.
    """
    mj = _require_mujoco()
    try:
        spec = mj.MjSpec.from_file(str(path))
    except Exception as e:  # noqa: BLE001 - MuJoCo raises ValueError with several lines
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"robot.file={str(path)!r}: MuJoCo cannot read it: {first}") from None
    roots = [b for b in spec.worldbody.bodies]
    if not roots:
        raise ValueError(f"robot.file={str(path)!r}: the model has no body")
    root = roots[0]
    if fmt == "urdf" and not root.joints:
        root.add_freejoint(name="root")
    if lift:
        root.pos = [root.pos[0], root.pos[1], root.pos[2] + lift]
    return spec


def _compile(spec: Any, path: Path) -> Any:
    try:
        with warnings.catch_warnings():  # deprecations of attributes the file uses
            warnings.simplefilter("ignore")
            return spec.compile()
    except Exception as e:  # noqa: BLE001
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise ValueError(f"robot.file={str(path)!r}: MuJoCo cannot compile it: {first}") from None


def set_collisions(model: Any, robot_bodies: np.ndarray) -> None:
    """Robot geoms collide with the world's only (in the compiled ``model``)."""
    on_robot = np.isin(model.geom_bodyid, robot_bodies)
    model.geom_contype[:] = np.where(on_robot, ROBOT_BITS[0], WORLD_BITS[0])
    model.geom_conaffinity[:] = np.where(on_robot, ROBOT_BITS[1], WORLD_BITS[1])


# --------------------------------------------------------------------------- reading


_JOINT_NAMES = {0: "free", 1: "ball", 2: "slide", 3: "hinge"}


def _name(mj: Any, model: Any, kind: Any, i: int, fallback: str) -> str:
    return mj.mj_id2name(model, kind, i) or f"{fallback}{i}"


def _actuated(mj: Any, model: Any, path: Path) -> dict[int, tuple[str, bool, float]]:
    """Joint id -> (actuator name, is a position actuator, its largest force: the force range,
    else gear × control range, else inf) of the model's actuators.

    Raises:
        ValueError: For an actuator the wiring cannot drive (one line).
    """
    out: dict[int, tuple[str, bool, float]] = {}
    allowed = ("allowed: motor, position or velocity actuators (gear 1 for position) on hinge or "
               "slide joints")
    for a in range(model.nu):
        name = _name(mj, model, mj.mjtObj.mjOBJ_ACTUATOR, a, "actuator")
        where = f"robot.file={str(path)!r}: actuator {name!r}"
        if model.actuator_trntype[a] != mj.mjtTrn.mjTRN_JOINT:
            kind = mj.mjtTrn(model.actuator_trntype[a]).name.split("_", 1)[1].lower()
            raise ValueError(f"{where} drives a {kind}, "
                             f"which the wiring cannot drive; {allowed}")
        j = int(model.actuator_trnid[a, 0])
        if _JOINT_NAMES[int(model.jnt_type[j])] not in ("hinge", "slide"):
            raise ValueError(f"{where} drives a {_JOINT_NAMES[int(model.jnt_type[j])]} joint; {allowed}")
        gain, bias = model.actuator_gainprm[a], model.actuator_biasprm[a]
        fixed = (model.actuator_gaintype[a] == mj.mjtGain.mjGAIN_FIXED
                 and model.actuator_dyntype[a] == mj.mjtDyn.mjDYN_NONE)
        motor = fixed and model.actuator_biastype[a] == mj.mjtBias.mjBIAS_NONE
        affine = fixed and model.actuator_biastype[a] == mj.mjtBias.mjBIAS_AFFINE
        position = affine and bias[0] == 0 and math.isclose(bias[1], -gain[0]) and gain[0] > 0 \
            and math.isclose(model.actuator_gear[a, 0], 1.0)
        velocity = affine and bias[0] == 0 and bias[1] == 0 and math.isclose(bias[2], -gain[0])
        if not (motor or position or velocity):
            raise ValueError(f"{where} is a general actuator (gains {list(gain[:3])}, bias "
                             f"{list(bias[:3])}) the wiring cannot drive; {allowed}")
        if j in out:
            raise ValueError(f"{where} drives joint {_name(mj, model, mj.mjtObj.mjOBJ_JOINT, j, 'joint')!r}, "
                             f"which actuator {out[j][0]!r} drives already; allowed: one actuator per joint")
        bound = math.inf
        if model.actuator_forcelimited[a]:
            bound = float(np.abs(model.actuator_forcerange[a]).max())
        elif model.actuator_ctrllimited[a]:
            bound = abs(float(model.actuator_gear[a, 0])) * float(np.abs(model.actuator_ctrlrange[a]).max())
        out[j] = (name, position, bound)
    return out


def _inertia_about(model: Any, data: Any, bodies: np.ndarray, anchor: np.ndarray,
                   axis: np.ndarray) -> tuple[float, float, float]:
    """(inertia about the axis through ``anchor``, mass, mass × distance of the centre of mass
    from the axis) of ``bodies``."""
    if len(bodies) == 0:
        return 0.0, 0.0, 0.0
    m = model.body_mass[bodies]
    r = data.xipos[bodies] - anchor
    perp = r - np.outer(r @ axis, axis)
    rot = data.ximat[bodies].reshape(-1, 3, 3)
    local = np.einsum("bji,j->bi", rot, axis)  # the axis in each body's inertial frame
    own = np.einsum("bi,bi->b", local * model.body_inertia[bodies], local)
    inertia = float(own.sum() + (m * np.einsum("bi,bi->b", perp, perp)).sum())
    mass = float(m.sum())
    com_perp = (m[:, None] * perp).sum(axis=0) / max(mass, 1e-300)
    return inertia, mass, mass * float(np.linalg.norm(com_perp))


def _subtree(model: Any, body: int, robot: np.ndarray) -> np.ndarray:
    out = []
    for b in robot:
        k = int(b)
        while k > 0 and k != body:
            k = int(model.body_parentid[k])
        if k == body:
            out.append(int(b))
    return np.array(out, dtype=int)


def servo_defaults(model: Any, data: Any, joint: int, robot: np.ndarray, floating: bool,
                   span: float) -> tuple[float, float, float, float]:
    """(kp, kd, max_torque, effective inertia) of the default servo of ``joint`` (module doc)."""
    body = int(model.jnt_bodyid[joint])
    sub = _subtree(model, body, robot)
    rest = np.setdiff1d(robot, sub)
    if int(model.jnt_type[joint]) == 2:  # slide: masses
        ic = float(model.body_mass[sub].sum())
        ip = float(model.body_mass[rest].sum())
        grav = 0.0
    else:
        anchor, axis = data.xanchor[joint], data.xaxis[joint]
        ic, _, grav = _inertia_about(model, data, sub, anchor, axis)
        ip = _inertia_about(model, data, rest, anchor, axis)[0]
    inertia = ic * ip / (ic + ip) if floating and ip > 0 else ic
    inertia = max(inertia, 1e-6)
    omega = 2.0 * math.pi * SERVO_HZ
    kp = omega * omega * inertia
    return kp, 2.0 * SERVO_DAMPING / omega, kp * span / 2.0 + _GRAVITY * grav, inertia


def _shapes(mj: Any, model: Any, links: list[int]) -> tuple[ShapeSpec, ...]:
    index = {b: i for i, b in enumerate(links)}
    kinds = {int(mj.mjtGeom.mjGEOM_BOX): "box", int(mj.mjtGeom.mjGEOM_SPHERE): "sphere",
             int(mj.mjtGeom.mjGEOM_CAPSULE): "capsule", int(mj.mjtGeom.mjGEOM_CYLINDER): "cylinder",
             int(mj.mjtGeom.mjGEOM_MESH): "mesh", int(mj.mjtGeom.mjGEOM_ELLIPSOID): "box"}
    out = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        kind = kinds.get(int(model.geom_type[g]))
        if b not in index or kind is None:
            continue
        size = model.geom_size[g]
        pos = model.geom_pos[g] - model.body_ipos[b]  # the link frame's origin: the centre of mass
        if kind == "mesh":
            centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
            rot = np.empty(9)
            mj.mju_quat2Mat(rot, model.geom_quat[g])
            pos = pos + rot.reshape(3, 3) @ centre
            dims: tuple[float, ...] = tuple(float(h) for h in half)
        elif kind == "box":
            dims = tuple(float(s) for s in size[:3])
        elif kind == "sphere":
            dims = (float(size[0]),)
        else:
            dims = (float(size[0]), float(size[1]))
        w, x, y, z = (float(q) for q in model.geom_quat[g])
        mat = int(model.geom_matid[g])
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
        out.append(ShapeSpec(index[b], kind, dims, (float(pos[0]), float(pos[1]), float(pos[2])),
                             (x, y, z, w), tuple(float(c) for c in rgba)))  # type: ignore[arg-type]
    return tuple(out)


def read_model(
    file: Any,
    engine: str = "mujoco",
    *,
    sensors: str = "angles",
    physics_dt: float | None = None,
    servo_kp: float | None = None,
    servo_kd: float | None = None,
    max_torque: float | None = None,
    max_speed: float = 10.0,
    speed_cap: float | None = 10.0,
    wiring: WiringSpec | None = None,
) -> ModelDescription:
    """Read a model file into a :class:`ModelDescription` (the module doc says how).

    Args:
        file: ``pkg://<package>/<path>`` or a path.
        engine: The engine that will run it (its format is checked).
        sensors: One of :data:`SENSOR_MODES`.
        physics_dt: Physics step, s (None: the model's own step if it divides 0.01 s into whole
            steps and is at most 0.002 s, else 0.002 s).
        servo_kp, servo_kd, max_torque: The servos' kp (N·m/rad), kd (s) and torque bound (N·m)
            for every servo and (max_torque) wheel; None: the per-joint defaults.
        max_speed: Wheel speed at |y| = 1 and the speed sensors' scale, rad/s.
        speed_cap: Largest link speed, m/s (None: off).
        wiring: Sensor wiring (default :class:`WiringSpec`).

    Raises:
        ValueError: One line: a missing file, a format the engine cannot read, a model MuJoCo
            cannot compile, no motor joint, an actuator the wiring cannot drive.
    """
    path = resolve_file(file)
    fmt = model_format(path)
    check_readable(path, fmt, engine)
    if sensors not in SENSOR_MODES:
        raise ValueError(f"sensors must be one of {SENSOR_MODES}, got {sensors!r}")
    mj = _require_mujoco()
    spec = load_spec(path, fmt)
    model = _compile(spec, path)
    data = mj.MjData(model)
    mj.mj_forward(model, data)
    root = int(model.body_rootid[1]) if model.nbody > 1 else 0
    robot = np.flatnonzero(model.body_rootid == root)
    robot = robot[robot > 0]
    floating = any(int(model.jnt_type[j]) == 0 for j in range(model.njnt) if int(model.jnt_bodyid[j]) == root)
    on_robot = np.isin(model.geom_bodyid, robot)
    # the robot's lowest point and horizontal extent at the start (geom bounding boxes)
    zmin, extent = math.inf, 0.0
    for g in np.flatnonzero(on_robot):
        rot = data.geom_xmat[g].reshape(3, 3)
        centre = data.geom_xpos[g] + rot @ model.geom_aabb[g, :3]
        half = np.abs(rot) @ model.geom_aabb[g, 3:]
        zmin = min(zmin, float(centre[2] - half[2]))
        extent = max(extent, float(np.linalg.norm(centre[:2] - data.xpos[root][:2]) + np.linalg.norm(half[:2])))
    lift = max(0.0, 0.005 - zmin) if floating and math.isfinite(zmin) else 0.0
    own_ground = any(int(model.geom_type[g]) == int(mj.mjtGeom.mjGEOM_PLANE) and not on_robot[g]
                     for g in range(model.ngeom))
    actuated = _actuated(mj, model, path)
    candidates = sorted(actuated) if actuated else [
        j for j in range(model.njnt) if int(model.jnt_type[j]) in (2, 3) and int(model.jnt_bodyid[j]) in robot
    ]
    motors, passive = [], []
    for j in range(model.njnt):
        name = _name(mj, model, mj.mjtObj.mjOBJ_JOINT, j, "joint")
        if j not in candidates:
            passive.append(name)
            continue
        limited = bool(model.jnt_limited[j])
        own = actuated.get(j, (None, False, math.inf))
        lo, hi = (float(x) for x in model.jnt_range[j])
        if limited and not hi > lo:
            limited = False
        if not limited and own[1]:
            raise ValueError(f"robot.file={str(path)!r}: position actuator {own[0]!r} drives the "
                             f"unlimited joint {name!r}; allowed: position actuators on limited joints")
        if limited:
            kp, kd, tau, inertia = servo_defaults(model, data, j, robot, floating, hi - lo)
            if own[1]:
                a = int(np.flatnonzero(model.actuator_trnid[:, 0] == j)[0])
                kp = float(model.actuator_gainprm[a, 0])
                kd = -float(model.actuator_biasprm[a, 2]) / kp
                tau = float(model.actuator_forcerange[a, 1]) if model.actuator_forcelimited[a] else math.inf
            else:
                kp = kp if servo_kp is None else float(servo_kp)
                kd = kd if servo_kd is None else float(servo_kd)
                tau = min(tau, own[2]) if max_torque is None else float(max_torque)
            motors.append(MotorSpec(name, "servo", lo, hi, own[0] if own[1] else None, kp, kd, tau, inertia))
        else:
            motors.append(MotorSpec(name, "wheel", -max_speed, max_speed, None, 0.0, 0.0, 0.0, 0.0))
    if not motors:
        raise ValueError(f"robot.file={str(path)!r}: the model has no motor joint (no actuated or "
                         "hinge/slide joint); allowed: a model with at least one hinge or slide joint")
    wheels = [i for i, m in enumerate(motors) if m.kind == "wheel"]
    if wheels:
        total = float(model.body_mass[robot].sum())
        jid = {_name(mj, model, mj.mjtObj.mjOBJ_JOINT, j, "joint"): j for j in range(model.njnt)}
        for i in wheels:
            body = int(model.jnt_bodyid[jid[motors[i].joint]])
            rho = float(model.geom_rbound[model.geom_bodyid == body].max(initial=0.05))
            tau = _GRAVITY * total * rho / len(wheels) if max_torque is None else float(max_torque)
            motors[i] = MotorSpec(motors[i].joint, "wheel", -max_speed, max_speed, None,
                                  tau / 0.1, 0.0, tau, 0.0)  # saturates at 0.1 rad/s of error
    if physics_dt is None:
        own_dt = float(model.opt.timestep)
        n = 0.01 / own_dt
        physics_dt = own_dt if own_dt <= 0.002 and abs(n - round(n)) < 1e-9 else 0.002
    from .base import physics_spec

    physics = physics_spec(physics_dt, max(1, int(model.opt.iterations)), 1.0, speed_cap)
    physics = PhysicsSpec(physics_dt=physics.physics_dt, solver_iterations=physics.solver_iterations,
                          gravity=float(-model.opt.gravity[2]) if model.opt.gravity[2] < 0 else _GRAVITY,
                          ground_friction=1.0, speed_cap=physics.speed_cap)
    links = [int(b) for b in robot]
    com = (model.body_mass[robot][:, None] * data.xipos[robot]).sum(axis=0) / float(model.body_mass[robot].sum())
    return ModelDescription(
        file=str(path),
        format=fmt,
        name=str(spec.modelname or path.stem),
        motors=tuple(motors),
        passive=tuple(passive),
        links=tuple(_name(mj, model, mj.mjtObj.mjOBJ_BODY, b, "body") for b in links),
        masses=tuple(float(model.body_mass[b]) for b in links),
        root_free=floating,
        lift=lift,
        extent=max(extent, 0.1),
        start_com=(float(com[0]), float(com[1])),
        own_ground=own_ground,
        sensors=sensors,
        max_speed=float(max_speed),
        shapes=_shapes(mj, model, links),
        wiring=wiring if wiring is not None else WiringSpec(),
        physics=physics,
    )
