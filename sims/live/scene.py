"""What the live page draws, as pure data (numpy only): each link's primitive shapes, the arena.

The shapes come from the robots' engine-neutral descriptions (:mod:`sims.robots.description`),
the same objects the engines build their worlds from, so the page shows the robot the engine
simulates: the ARMBAND's plates, the TWOWHEELED's capsule body and two wheels, and, for a
description that lists ``shapes`` (the model-file robots), those shapes as given. The arena's
walls and obstacles come from :func:`sims.robots.arena.arena_boxes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sims.robots.arena import ArenaSpec, arena_boxes
from sims.robots.description import ArmbandDescription, TwoWheeledDescription

__all__ = ["Shape", "link_shapes", "arena_shapes", "quat_xyzw_to_wxyz"]

#: Shape kinds the page draws (a mesh is drawn as its bounding box: the page never loads files).
KINDS = ("box", "sphere", "capsule", "cylinder", "mesh")

_IDENTITY = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Shape:
    """One primitive attached to a link, in the link's frame.

    Attributes:
        link: Index into ``state().link_poses[b]`` (the frame the shape moves with).
        kind: One of :data:`KINDS`.
        size: box/mesh: full extents (x, y, z), m; sphere: (radius,); cylinder and capsule:
            (radius, length), the axis along the shape's z (a capsule's length between its cap
            centres).
        pos: Offset in the link frame, m.
        quat: Rotation in the link frame, xyzw.
        rgba: Colour, 0 … 1.
    """

    link: int
    kind: str
    size: tuple[float, ...]
    pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    quat: tuple[float, float, float, float] = _IDENTITY
    rgba: tuple[float, float, float, float] = (0.8, 0.5, 0.2, 1.0)


_PLATE0 = (0.1, 0.3, 0.85, 1.0)  # plate 0 stands out, so rolling shows
_PLATE = (0.85, 0.35, 0.05, 1.0)
_BODY = (0.2, 0.5, 0.9, 1.0)
_WHEEL = (0.15, 0.15, 0.15, 1.0)
#: z to x: a quarter turn about y (xyzw).
_Z_TO_X = (0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4))
#: z to y: a quarter turn about x (xyzw).
_Z_TO_Y = (-math.sin(math.pi / 4), 0.0, 0.0, math.cos(math.pi / 4))


def link_shapes(description: Any) -> list[Shape]:
    """The shapes of one robot, each tied to its link.

    ARMBAND: plate i is link i, a box (length × width × thickness) along the link's x, y, z
    (sims/robots/raster.py draws the same). TWOWHEELED: link 0 the capsule along x, links 1 and 2
    the wheels (cylinders whose axis is the link's y). Any description with a ``shapes`` tuple
    (:class:`sims.robots.modelfile.ShapeSpec`: link, kind, size in MuJoCo's halves, pos, quat,
    rgba; the model-file robots): those shapes.

    Raises:
        ValueError: A description of no known kind, or a shape of an unknown kind.
    """
    if isinstance(description, ArmbandDescription):
        p = description.plate
        return [
            Shape(i, "box", (p.length, p.width, p.thickness), rgba=_PLATE0 if i == 0 else _PLATE)
            for i in range(description.segments)
        ]
    if isinstance(description, TwoWheeledDescription):
        d = description
        wheel = (d.wheel.radius, d.wheel.width)
        return [
            Shape(0, "capsule", (d.body_radius, d.body_length), quat=_Z_TO_X, rgba=_BODY),
            Shape(1, "cylinder", wheel, quat=_Z_TO_Y, rgba=_WHEEL),
            Shape(2, "cylinder", wheel, quat=_Z_TO_Y, rgba=_WHEEL),
        ]
    shapes = getattr(description, "shapes", None)
    if shapes is None:
        raise ValueError(
            f"the live page draws ArmbandDescription, TwoWheeledDescription or a description "
            f"with shapes, got {type(description).__name__}"
        )
    out = []
    for s in shapes:
        kind = str(s.kind)
        if kind not in KINDS:
            raise ValueError(f"shape kind must be one of {KINDS}, got {kind!r}")
        rgba = tuple(float(c) for c in getattr(s, "rgba", (0.7, 0.7, 0.7, 1.0)))
        half = [float(v) for v in np.atleast_1d(s.size)]
        # ShapeSpec sizes are MuJoCo's halves: box/mesh half extents, cylinder/capsule
        # (radius, half length); a sphere's is its radius.
        if kind in ("box", "mesh"):
            size = tuple(2.0 * h for h in half[:3])
        elif kind in ("cylinder", "capsule"):
            size = (half[0], 2.0 * half[1])
        else:
            size = (half[0],)
        out.append(
            Shape(
                int(s.link),
                kind,
                size,
                tuple(float(v) for v in s.pos),  # type: ignore[arg-type]
                tuple(float(v) for v in s.quat),  # type: ignore[arg-type]
                rgba,  # type: ignore[arg-type]
            )
        )
    return out


def arena_shapes(arena: ArenaSpec | None) -> list[Shape]:
    """The arena's walls and obstacles as boxes in the robot's own frame (none on a plane)."""
    if arena is None:
        return []
    out = []
    for (x, y), (hx, hy), yaw, height in arena_boxes(arena, (0.0, 0.0)):
        quat = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        out.append(
            Shape(-1, "box", (2 * hx, 2 * hy, height), (x, y, height / 2), quat, (0.6, 0.6, 0.62, 1.0))
        )
    return out


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Reorder quaternions [..., 4] from xyzw (the robots') to wxyz (viser's)."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)
