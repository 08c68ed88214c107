"""The catalogue robots, snake and hexapod: engine-neutral descriptions and their model files.

:class:`SnakeSpec` (a chain of capsules lying on the ground, the Schlange family of LPZRobots) and
:class:`HexapodSpec` (a box body on six three-joint legs, standing) are frozen dataclasses in SI
units (m, kg, rad). Each writes the same robot as MJCF (:meth:`~SnakeSpec.to_mjcf`, for MuJoCo)
and as URDF (:meth:`~SnakeSpec.to_urdf`, for PyBullet): both writers read one list of links
(:meth:`~SnakeSpec.links`), so masses, inertias, shapes, joint axes, ranges and friction are the
same numbers in both files. The files declare no actuators: every hinge is a motor joint of the
model-file robot (:class:`sims.robots.model.ModelRobot`), driven by its bounded PD servo law in
either engine; the root is free (a floating base).

:class:`Snake` and :class:`Hexapod` are that ModelRobot built from the generated file. The file is
written once per content into a cache folder (:func:`model_file`): ``$GSO_MODEL_CACHE`` if set,
else ``$XDG_CACHE_HOME/gso-torch/models`` (``~/.cache/gso-torch/models``), named
``<kind>-<sha256 of the text, 16 hex>.<xml|urdf>`` and written atomically, so two runs (or two
lanes, or a resumed run) with the same spec read the same file and a changed spec never reuses an
old one.

Where the numbers come from: the defaults are the robots of the authors' ``guidingCMC/Snake`` and
``guidingCMC/Hexapod`` simulations in LPZRobots (read to learn the dimensions; no code taken):
docs/robots.md, "The catalogue: snake and hexapod", lists them and where ours differ (the
authors' snake slides on anisotropic friction, which neither file format can state; their hexapod
has spring knees and 12 motors, ours 18 servos).

Conventions: every link frame is parallel to the robot's frame (+x forward, +z up), shapes carry
their own orientation; the root link's frame sits on the ground at the robot's origin and its
contents are raised, so the file needs no base pose. A hinge angle 0 is the pose written here.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from gso_torch._checks import ArgumentError

from .checks import check_float, check_int
from .model import ModelRobot

__all__ = [
    "Shape",
    "Link",
    "SnakeSpec",
    "HexapodSpec",
    "model_file",
    "cache_dir",
    "total_mass",
    "snake_teacher_map",
    "hexapod_teacher_map",
    "TRIPOD_LEG_MAP",
    "Snake",
    "Hexapod",
]

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z), MuJoCo's order

#: Mass (kg) and principal inertia (kg·m²) of the massless connector between the two hip hinges
#: of a hexapod leg (URDF needs a link between two joints; MJCF gets the same link).
CONNECTOR_MASS = 1e-3
CONNECTOR_INERTIA = 1e-6


# ------------------------------------------------------------------------------ geometry helpers
def _quat_z_to(d: Vec3) -> Quat:
    """The rotation (w, x, y, z) that turns +z into the unit vector ``d``."""
    n = math.sqrt(sum(c * c for c in d))
    dx, dy, dz = (c / n for c in d)
    ax, ay = -dy, dx  # z × d
    s = math.hypot(ax, ay)
    if s < 1e-12:
        return (1.0, 0.0, 0.0, 0.0) if dz > 0 else (0.0, 1.0, 0.0, 0.0)
    angle = math.atan2(s, dz)
    k = math.sin(angle / 2) / s
    return (math.cos(angle / 2), ax * k, ay * k, 0.0)


def _rpy(q: Quat) -> Vec3:
    """URDF roll-pitch-yaw (R = Rz(yaw) Ry(pitch) Rx(roll)) of the rotation ``q`` (w, x, y, z)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return (roll, pitch, yaw)


def _capsule_inertia(mass: float, radius: float, length: float) -> tuple[float, float]:
    """(transverse, axial) principal inertia of a solid capsule (cylinder ``length`` + two
    hemispheres of ``radius``), uniform density, about its centre, kg·m²."""
    vc, vs = math.pi * radius**2 * length, 4.0 / 3.0 * math.pi * radius**3
    mc, ms = mass * vc / (vc + vs), mass * vs / (vc + vs)
    axial = mc * radius**2 / 2 + ms * 2 * radius**2 / 5
    trans = mc * (radius**2 / 4 + length**2 / 12) + ms * (2 * radius**2 / 5 + length**2 / 4 + 3 * length * radius / 8)
    return trans, axial


def _f(v: float) -> str:
    return repr(round(float(v), 12))


def _v(v: tuple[float, ...]) -> str:
    return " ".join(_f(c) for c in v)


@dataclass(frozen=True)
class Shape:
    """One collision shape in its link's frame.

    Attributes:
        kind: ``"capsule"`` (``size`` = radius, cylinder length, m; axis = local z) or ``"box"``
            (``size`` = full extents x, y, z, m).
        size: As above.
        pos: Centre in the link frame, m.
        quat: Orientation (w, x, y, z) in the link frame.
    """

    kind: Literal["capsule", "box"]
    size: tuple[float, ...]
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Link:
    """One rigid link and the joint that holds it to its parent (none for the root).

    Attributes:
        name: Link name (the joint is ``name + "_joint"``... given by ``joint``).
        parent: Parent link's name; None for the root (a free body).
        origin: This link's frame in the parent's frame, m (frames are never rotated).
        joint: The hinge's name (None only for the root).
        axis: Hinge axis in the link frame (a unit vector).
        limit: Hinge range (lower, upper), rad.
        mass: kg.
        com: Centre of mass in the link frame, m.
        inertia: Principal moments, kg·m², about the axes of ``inertia_quat``.
        inertia_quat: Orientation (w, x, y, z) of the principal axes in the link frame.
        shapes: Collision shapes (a connector link has none).
    """

    name: str
    parent: str | None
    origin: Vec3
    joint: str | None
    axis: Vec3
    limit: tuple[float, float]
    mass: float
    com: Vec3
    inertia: Vec3
    inertia_quat: Quat = (1.0, 0.0, 0.0, 0.0)
    shapes: tuple[Shape, ...] = ()


def _capsule_link(name: str, parent: str | None, origin: Vec3, joint: str | None, axis: Vec3,
                  limit: tuple[float, float], mass: float, radius: float, length: float,
                  centre: Vec3, direction: Vec3) -> Link:
    q = _quat_z_to(direction)
    trans, axial = _capsule_inertia(mass, radius, length)
    return Link(name, parent, origin, joint, axis, limit, mass, centre, (trans, trans, axial), q,
                (Shape("capsule", (radius, length), centre, q),))


# ------------------------------------------------------------------------------------ writers
def _mjcf(model: str, links: list[Link], friction: float) -> str:
    """MJCF text of the link tree: a free root, hinges with ranges, explicit inertials, capsule
    and box geoms with ``friction``; no actuators (the model robot's servo law drives them).
    Self-collisions are off (contype 2, conaffinity 1: the robot touches the ground, whose geoms
    have contype 1, but never itself), as PyBullet's default for a URDF. The geoms have priority
    1, so a contact with the ground (priority 0, friction 1) takes the robot's ``friction`` (MuJoCo
    would otherwise take the larger of the two); PyBullet multiplies the two, 1 · ``friction``."""
    children: dict[str | None, list[Link]] = {}
    for link in links:
        children.setdefault(link.parent, []).append(link)
    out = [f'<mujoco model="{model}">',
           '  <compiler angle="radian" autolimits="true"/>',
           "  <worldbody>"]

    def body(link: Link, depth: int) -> None:
        pad = "  " * depth
        out.append(f'{pad}<body name="{link.name}" pos="{_v(link.origin)}">')
        if link.joint is None:
            out.append(f'{pad}  <freejoint name="root"/>')
        else:
            out.append(f'{pad}  <joint name="{link.joint}" type="hinge" axis="{_v(link.axis)}" '
                       f'range="{_v(link.limit)}"/>')
        out.append(f'{pad}  <inertial pos="{_v(link.com)}" quat="{_v(link.inertia_quat)}" '
                   f'mass="{_f(link.mass)}" diaginertia="{_v(link.inertia)}"/>')
        for s in link.shapes:
            size = (s.size[0], s.size[1] / 2) if s.kind == "capsule" else tuple(c / 2 for c in s.size)
            out.append(f'{pad}  <geom name="{link.name}_{s.kind}" type="{s.kind}" size="{_v(size)}" '
                       f'pos="{_v(s.pos)}" quat="{_v(s.quat)}" contype="2" conaffinity="1" condim="3" priority="1" '
                       f'friction="{_f(friction)} 0.005 0.0001"/>')
        for child in children.get(link.name, []):
            body(child, depth + 1)
        out.append(f"{pad}</body>")

    for root in children[None]:
        body(root, 2)
    out += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(out)


def _urdf(model: str, links: list[Link], friction: float) -> str:
    """URDF text of the same link tree (PyBullet's ``<capsule>`` and ``<contact>`` extensions;
    MuJoCo compiles it as well): revolute joints with the same ranges, the same inertials."""
    out = ['<?xml version="1.0"?>', f'<robot name="{model}">']
    for link in links:
        out.append(f'  <link name="{link.name}">')
        out.append(f'    <contact><lateral_friction value="{_f(friction)}"/></contact>')
        out.append("    <inertial>")
        out.append(f'      <origin xyz="{_v(link.com)}" rpy="{_v(_rpy(link.inertia_quat))}"/>')
        ixx, iyy, izz = link.inertia
        out.append(f'      <mass value="{_f(link.mass)}"/>')
        out.append(f'      <inertia ixx="{_f(ixx)}" iyy="{_f(iyy)}" izz="{_f(izz)}" ixy="0" ixz="0" iyz="0"/>')
        out.append("    </inertial>")
        for s in link.shapes:
            geom = (f'<capsule radius="{_f(s.size[0])}" length="{_f(s.size[1])}"/>' if s.kind == "capsule"
                    else f'<box size="{_v(s.size)}"/>')
            out.append(f'    <collision><origin xyz="{_v(s.pos)}" rpy="{_v(_rpy(s.quat))}"/>'
                       f"<geometry>{geom}</geometry></collision>")
            out.append(f'    <visual><origin xyz="{_v(s.pos)}" rpy="{_v(_rpy(s.quat))}"/>'
                       f"<geometry>{geom}</geometry></visual>")
        out.append("  </link>")
    for link in links:
        if link.parent is None:
            continue
        out.append(f'  <joint name="{link.joint}" type="revolute">')
        out.append(f'    <parent link="{link.parent}"/><child link="{link.name}"/>')
        out.append(f'    <origin xyz="{_v(link.origin)}" rpy="0 0 0"/><axis xyz="{_v(link.axis)}"/>')
        out.append(f'    <limit lower="{_f(link.limit[0])}" upper="{_f(link.limit[1])}" effort="1000" velocity="100"/>')
        out.append("  </joint>")
    out += ["</robot>", ""]
    return "\n".join(out)


def total_mass(links: list[Link]) -> float:
    """Sum of the links' masses, kg."""
    return sum(link.mass for link in links)


# --------------------------------------------------------------------------------------- snake
@dataclass(frozen=True)
class SnakeSpec:
    """A snake: ``segments`` capsules in a row along +x, lying on the ground, hinged at the
    midpoints between neighbouring centres (segment 0 is the tail at −x, the last the head).

    Defaults: the authors' ``guidingCMC/Snake`` (a ``SchlangeServo`` of 14 segments, 0.8 m apart,
    capsules of radius 0.16 m, 0.1 kg each, joint stops ±π/4; docs/robots.md).

    Attributes:
        segments: Number of capsules, 2 … 64 (segments − 1 hinges, all motors).
        segment_length: Centre-to-centre distance = the capsule's cylinder length, m.
        radius: Capsule radius, m (neighbours overlap by 2·radius at the hinges; self-collisions
            are off).
        segment_mass: kg per capsule.
        joint_limit: Each hinge's range is ±joint_limit, rad, in (0, π/2].
        hinges: ``"planar"``: every axis vertical (the chain bends in the ground plane, as the
            authors' SchlangeServo); ``"alternating"``: vertical, horizontal (across the chain),
            vertical, … (the chain also lifts and rolls).
        friction: Coulomb coefficient of every capsule against the ground (isotropic).
    """

    segments: int = 14
    segment_length: float = 0.8
    radius: float = 0.16
    segment_mass: float = 0.1
    joint_limit: float = math.pi / 4
    hinges: str = "planar"
    friction: float = 0.5

    def __post_init__(self) -> None:
        check_int("segments", self.segments, 2, 64)
        check_float("segment_length", self.segment_length, 0.0, 10.0, low_open=True)
        check_float("radius", self.radius, 0.0, 5.0, low_open=True)
        check_float("segment_mass", self.segment_mass, 0.0, 100.0, low_open=True)
        check_float("joint_limit", self.joint_limit, 0.0, math.pi / 2, low_open=True)
        check_float("friction", self.friction, 0.0, 10.0)
        if self.hinges not in ("planar", "alternating"):
            raise ArgumentError("hinges", "one of 'planar', 'alternating'", self.hinges)

    @property
    def n_joints(self) -> int:
        """Number of hinges (= motors), segments − 1."""
        return self.segments - 1

    def links(self) -> list[Link]:
        """The link tree: the tail segment is the free root, each next one hinged to it."""
        L, r, m = self.segment_length, self.radius, self.segment_mass
        x0 = -(self.segments - 1) / 2 * L  # chain centred on the origin
        lim = (-self.joint_limit, self.joint_limit)
        out = [_capsule_link("seg0", None, (0.0, 0.0, 0.0), None, (0.0, 0.0, 1.0), lim, m, r, L,
                             (x0, 0.0, r), (1.0, 0.0, 0.0))]
        for i in range(1, self.segments):
            axis = (0.0, 0.0, 1.0) if self.hinges == "planar" or i % 2 == 1 else (0.0, 1.0, 0.0)
            # seg1's frame sits at hinge 1 (half a segment past seg0's centre), later ones a segment on
            origin = (x0 + L / 2, 0.0, r) if i == 1 else (L, 0.0, 0.0)
            out.append(_capsule_link(f"seg{i}", f"seg{i - 1}", origin, f"hinge{i}", axis, lim, m, r, L,
                                     (L / 2, 0.0, 0.0), (1.0, 0.0, 0.0)))
        return out

    def to_mjcf(self) -> str:
        """The snake as MJCF (MuJoCo)."""
        return _mjcf("snake", self.links(), self.friction)

    def to_urdf(self) -> str:
        """The snake as URDF (PyBullet)."""
        return _urdf("snake", self.links(), self.friction)


def snake_teacher_map(n_motors: int, shift: int = 1) -> list[int]:
    """Cross-motor map along the chain: motor i learns from motor ``(i + shift) mod n`` (its
    neighbour towards the head for shift 1, the last wrapping to the first). The authors'
    guidingCMC/Snake used the same form with shift 8 of 13."""
    check_int("shift", shift, -n_motors + 1, n_motors - 1)
    return [(i + shift) % n_motors for i in range(n_motors)]


# ------------------------------------------------------------------------------------- hexapod
#: The tripod map of the authors' guidingCMC/Hexapod: leg L learns from leg ``TRIPOD_LEG_MAP[L]``
#: (legs counted from back to front, even = right, odd = left): 0 → 4 → 3 → 0 (back right, front
#: right, middle left: one tripod) and 1 → 5 → 2 → 1 (the other).
TRIPOD_LEG_MAP: tuple[int, ...] = (4, 5, 1, 0, 3, 2)


@dataclass(frozen=True)
class HexapodSpec:
    """A hexapod: a box body and six legs (three pairs, back to front), each leg a thigh and a
    shin capsule with three hinges: hip up/down (about the body's long axis), hip back/forward
    (about the vertical) and the knee (parallel to the first). Leg ``L`` is right (y < 0) for
    even L; its motors are 3L (up/down), 3L + 1 (forward), 3L + 2 (knee), positive = up, forward
    and knee stretched outwards on both sides. It starts standing, feet on the ground.

    Defaults: the authors' ``guidingCMC/Hexapod`` (body 1 × 1/3 × 1/5 m of 0.7 kg, legs 0.6 m,
    two capsules of radius 0.06 m and 0.025 kg each, hip ranges ±π/8 up/down and ±π/4
    forward, knee ±π/4 and the shin bent 1.5 rad down from the thigh; docs/robots.md).

    Attributes:
        body_length, body_width, body_height: The body box, m.
        body_mass: kg.
        leg_length: Thigh + shin, m (each half of it).
        leg_radius: Capsule radius of thigh and shin, m.
        segment_mass: kg of each thigh and each shin.
        leg_spread: Distance from the back to the front hip along the body, m.
        hip_range_vertical: Up/down range ±, rad.
        hip_range_horizontal: Back/forward range ±, rad.
        knee_range: Knee range ±, rad.
        knee_bend: The shin's angle below the thigh at knee angle 0, rad.
        friction: Coulomb coefficient of every shape against the ground.
    """

    body_length: float = 1.0
    body_width: float = 1.0 / 3.0
    body_height: float = 1.0 / 5.0
    body_mass: float = 0.7
    leg_length: float = 0.6
    leg_radius: float = 0.06
    segment_mass: float = 0.025
    leg_spread: float = 0.9
    hip_range_vertical: float = math.pi / 8
    hip_range_horizontal: float = math.pi / 4
    knee_range: float = math.pi / 4
    knee_bend: float = 1.5
    friction: float = 1.0

    def __post_init__(self) -> None:
        for name in ("body_length", "body_width", "body_height", "leg_length", "leg_radius", "leg_spread"):
            check_float(name, getattr(self, name), 0.0, 10.0, low_open=True)
        check_float("body_mass", self.body_mass, 0.0, 1000.0, low_open=True)
        check_float("segment_mass", self.segment_mass, 0.0, 100.0, low_open=True)
        for name in ("hip_range_vertical", "hip_range_horizontal", "knee_range"):
            check_float(name, getattr(self, name), 0.0, math.pi / 2, low_open=True)
        check_float("knee_bend", self.knee_bend, 0.0, math.pi / 2)
        check_float("friction", self.friction, 0.0, 10.0)

    @property
    def n_joints(self) -> int:
        """Number of hinges (= motors): 6 legs × 3."""
        return 18

    def links(self) -> list[Link]:
        """The link tree: the body is the free root; per leg a connector (hip up/down), the thigh
        (hip forward) and the shin (knee)."""
        half = self.leg_length / 2
        r = self.leg_radius
        c, s = math.cos(self.knee_bend), math.sin(self.knee_bend)
        # The hips sit a third of the body height below its top (body_height/6 below its
        # centre), as the authors'; the body is raised until the feet touch the ground.
        hip_z = -self.body_height / 6
        foot_drop = half * s + r  # hip to the lowest point of the shin at knee angle 0
        body_z = foot_drop - hip_z
        out = [Link("body", None, (0.0, 0.0, 0.0), None, (0.0, 0.0, 1.0), (0.0, 0.0), self.body_mass,
                    (0.0, 0.0, body_z),
                    (self.body_mass / 12 * (self.body_width**2 + self.body_height**2),
                     self.body_mass / 12 * (self.body_length**2 + self.body_height**2),
                     self.body_mass / 12 * (self.body_length**2 + self.body_width**2)),
                    shapes=(Shape("box", (self.body_length, self.body_width, self.body_height),
                                  (0.0, 0.0, body_z)),))]
        x_back = -self.body_length / 2.2
        gap = self.leg_spread / 2
        for leg in range(6):
            side = -1.0 if leg % 2 == 0 else 1.0  # even: right (y < 0)
            hip = (x_back + (leg // 2) * gap, side * self.body_width / 2, body_z + hip_z)
            up = (side, 0.0, 0.0)  # positive angle lifts the leg on either side
            fwd = (0.0, 0.0, -side)  # positive angle swings it towards +x
            out.append(Link(f"hip{leg}", "body", hip, f"leg{leg}_updown", up,
                            (-self.hip_range_vertical, self.hip_range_vertical), CONNECTOR_MASS,
                            (0.0, 0.0, 0.0), (CONNECTOR_INERTIA,) * 3))
            out.append(_capsule_link(f"thigh{leg}", f"hip{leg}", (0.0, 0.0, 0.0), f"leg{leg}_forward", fwd,
                                     (-self.hip_range_horizontal, self.hip_range_horizontal),
                                     self.segment_mass, r, half, (0.0, side * half / 2, 0.0), (0.0, side, 0.0)))
            shin_dir = (0.0, side * c, -s)
            out.append(_capsule_link(f"shin{leg}", f"thigh{leg}", (0.0, side * half, 0.0), f"leg{leg}_knee", up,
                                     (-self.knee_range, self.knee_range), self.segment_mass, r, half,
                                     tuple(d * half / 2 for d in shin_dir), shin_dir))  # type: ignore[arg-type]
        return out

    def to_mjcf(self) -> str:
        """The hexapod as MJCF (MuJoCo)."""
        return _mjcf("hexapod", self.links(), self.friction)

    def to_urdf(self) -> str:
        """The hexapod as URDF (PyBullet)."""
        return _urdf("hexapod", self.links(), self.friction)


def hexapod_teacher_map(leg_map: tuple[int, ...] = TRIPOD_LEG_MAP) -> list[int]:
    """Cross-motor map between the legs: motor j of leg L learns from motor j of leg
    ``leg_map[L]`` (default: the authors' tripod cycles, :data:`TRIPOD_LEG_MAP`)."""
    if sorted(leg_map) != list(range(6)):
        raise ArgumentError("leg_map", "a permutation of the six legs 0..5", leg_map)
    return [3 * leg_map[leg] + j for leg in range(6) for j in range(3)]


# --------------------------------------------------------------------------------------- files
def cache_dir() -> Path:
    """Where generated model files live: ``$GSO_MODEL_CACHE``, else
    ``$XDG_CACHE_HOME/gso-torch/models`` (default ``~/.cache/gso-torch/models``)."""
    env = os.environ.get("GSO_MODEL_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(xdg) / "gso-torch" / "models"


def model_file(spec: SnakeSpec | HexapodSpec, fmt: Literal["mjcf", "urdf"], directory: Any = None) -> Path:
    """The spec's model file in format ``fmt``, written once per content: the name is the kind and
    the text's SHA-256 (16 hex digits), the write atomic (a temporary file renamed), so equal
    specs share one file and a changed spec gets a new one. ``directory``: None = :func:`cache_dir`."""
    if fmt not in ("mjcf", "urdf"):
        raise ArgumentError("fmt", "one of 'mjcf', 'urdf'", fmt)
    text = spec.to_mjcf() if fmt == "mjcf" else spec.to_urdf()
    kind = "snake" if isinstance(spec, SnakeSpec) else "hexapod"
    folder = Path(directory) if directory is not None else cache_dir()
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    path = folder / f"{kind}-{digest}.{'xml' if fmt == 'mjcf' else 'urdf'}"
    if path.is_file() and path.read_text() == text:
        return path
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{kind}-", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return path


# -------------------------------------------------------------------------------------- robots
_ENGINE_FORMAT: dict[str, Literal["mjcf", "urdf"]] = {"mujoco": "mjcf", "pybullet": "urdf"}


class _Catalogued(ModelRobot):
    """A ModelRobot whose file is generated from a spec (MJCF for MuJoCo, URDF for PyBullet)."""

    _spec: SnakeSpec | HexapodSpec
    _engine_name: str

    def model_file(self, file: str) -> Any:
        """The spec's generated file for the engine (:func:`model_file`); ``file`` is unused."""
        return str(model_file(self._spec, _ENGINE_FORMAT[self._engine_name]))

    @property
    def spec(self) -> SnakeSpec | HexapodSpec:
        """The engine-neutral description the file was written from."""
        return self._spec


class Snake(_Catalogued):
    """The catalogue snake (:class:`SnakeSpec`) as a model-file robot: ``robot=snake``.

    Motors: the ``segments − 1`` hinges, tail to head; sensors: their angles over ±joint_limit,
    wired as every model robot's. ``v``: the centre of mass's speed along the tail segment's +x
    (towards the head at the start). Default cross-motor map: :func:`snake_teacher_map` with
    ``cmc_shift`` (motor i learns from motor i + shift mod m). The servo defaults are the
    authors' (power 5 N·m/rad, damping 0.05 s), not the model robot's inertia rule (which, for a
    chain 11 m long, gives the middle joints kilonewton-metres).

    Args:
        engine: ``"mujoco"`` (MJCF) or ``"pybullet"`` (URDF).
        batch_size: B robots.
        segments, segment_length, radius, segment_mass, joint_limit, hinges, friction: the
            :class:`SnakeSpec` (m, kg, rad).
        cmc_shift: The default cross-motor map's shift (1: the neighbour towards the head).
        servo_kp, servo_kd, max_torque, physics_dt, sensors, speed_cap, lane_spacing, lane_offset,
        efference_weight, sensor_noise, wiring, gui, integrator: as :class:`ModelRobot`.
    """

    def __init__(
        self,
        engine: str = "mujoco",
        batch_size: int = 1,
        segments: int = 14,
        segment_length: float = 0.8,
        radius: float = 0.16,
        segment_mass: float = 0.1,
        joint_limit: float = math.pi / 4,
        hinges: str = "planar",
        friction: float = 0.5,
        cmc_shift: int = 1,
        physics_dt: float | None = None,
        sensors: str = "angles",
        servo_kp: float | None = 5.0,
        servo_kd: float | None = 0.05,
        max_torque: float | None = 10.0,
        speed_cap: float | None = 10.0,
        lane_spacing: float | None = None,
        lane_offset: int = 0,
        efference_weight: float = 0.75,
        sensor_noise: float = 0.05,
        wiring: bool = True,
        gui: bool = False,
        integrator: str | None = None,
    ) -> None:
        self._spec = SnakeSpec(segments, segment_length, radius, segment_mass, joint_limit, hinges, friction)
        self._engine_name = _engine(engine)
        self.cmc_shift = check_int("cmc_shift", cmc_shift, -(segments - 2), segments - 2)
        super().__init__("", engine, batch_size, physics_dt, sensors, servo_kp, servo_kd, max_torque,
                         speed_cap=speed_cap, lane_spacing=lane_spacing, lane_offset=lane_offset,
                         efference_weight=efference_weight, sensor_noise=sensor_noise, wiring=wiring,
                         gui=gui, integrator=integrator)

    def default_teacher_map(self) -> list[int]:
        """Along the chain: :func:`snake_teacher_map` (n_motors, cmc_shift)."""
        return snake_teacher_map(self.n_motors, self.cmc_shift)


class Hexapod(_Catalogued):
    """The catalogue hexapod (:class:`HexapodSpec`) as a model-file robot: ``robot=hexapod``.

    Motors (18): per leg, back to front and right before left, hip up/down, hip forward, knee;
    sensors their angles. ``v``: the centre of mass's speed along the body's +x. Default
    cross-motor map: the authors' tripod cycles (:func:`hexapod_teacher_map`). Servos: the model
    robot's per-joint defaults (its inertia rule, kp 0.9-4 N·m/rad and bounds 0.7-2.7 N·m here,
    the size of the authors' 1-2 N·m).

    Args:
        engine: ``"mujoco"`` (MJCF) or ``"pybullet"`` (URDF).
        batch_size: B robots.
        body_length … friction: the :class:`HexapodSpec` (m, kg, rad).
        servo_kp, servo_kd, max_torque, physics_dt, sensors, speed_cap, lane_spacing, lane_offset,
        efference_weight, sensor_noise, wiring, gui, integrator: as :class:`ModelRobot`.
    """

    def __init__(
        self,
        engine: str = "mujoco",
        batch_size: int = 1,
        body_length: float = 1.0,
        body_width: float = 1.0 / 3.0,
        body_height: float = 1.0 / 5.0,
        body_mass: float = 0.7,
        leg_length: float = 0.6,
        leg_radius: float = 0.06,
        segment_mass: float = 0.025,
        hip_range_vertical: float = math.pi / 8,
        hip_range_horizontal: float = math.pi / 4,
        knee_range: float = math.pi / 4,
        knee_bend: float = 1.5,
        friction: float = 1.0,
        physics_dt: float | None = None,
        sensors: str = "angles",
        servo_kp: float | None = None,
        servo_kd: float | None = None,
        max_torque: float | None = None,
        speed_cap: float | None = 10.0,
        lane_spacing: float | None = None,
        lane_offset: int = 0,
        efference_weight: float = 0.75,
        sensor_noise: float = 0.05,
        wiring: bool = True,
        gui: bool = False,
        integrator: str | None = None,
    ) -> None:
        self._spec = HexapodSpec(body_length, body_width, body_height, body_mass, leg_length, leg_radius,
                                 segment_mass, 0.9 * body_length, hip_range_vertical, hip_range_horizontal,
                                 knee_range, knee_bend, friction)
        self._engine_name = _engine(engine)
        super().__init__("", engine, batch_size, physics_dt, sensors, servo_kp, servo_kd, max_torque,
                         speed_cap=speed_cap, lane_spacing=lane_spacing, lane_offset=lane_offset,
                         efference_weight=efference_weight, sensor_noise=sensor_noise, wiring=wiring,
                         gui=gui, integrator=integrator)

    def default_teacher_map(self) -> list[int]:
        """Between the legs: the authors' tripod cycles (:func:`hexapod_teacher_map`)."""
        return hexapod_teacher_map()


def _engine(engine: str) -> str:
    if engine not in _ENGINE_FORMAT:
        raise ArgumentError("engine", f"one of {tuple(_ENGINE_FORMAT)}", engine)
    return engine
