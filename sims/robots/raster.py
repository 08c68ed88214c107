"""The flat drawing of one robot's link poses (numpy only): the frame a robot gives where its
engine cannot draw (MuJoCo without OpenGL), :meth:`sims.robots.BatchedRobot.render`."""

from __future__ import annotations

from typing import Any

import numpy as np

from .description import ArmbandDescription, TwoWheeledDescription
from .geometry import quat_to_mats

__all__ = ["rasterise_poses"]

_BG = np.array([235, 235, 240], dtype=np.uint8)


def _fill_quad(img: np.ndarray, quad: np.ndarray, color: tuple[int, int, int]) -> None:
    """Fill the convex quadrilateral ``quad`` [4, 2] (pixel coordinates, any winding)."""
    h, w = img.shape[:2]
    x0, y0 = np.floor(quad.min(axis=0)).astype(int)
    x1, y1 = np.ceil(quad.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
    if x1 < x0 or y1 < y0:
        return
    yy, xx = np.mgrid[y0 : y1 + 1, x0 : x1 + 1]
    pts = np.stack([xx + 0.5, yy + 0.5], axis=-1)
    sign = None
    inside = np.ones(xx.shape, dtype=bool)
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        cross = (b[0] - a[0]) * (pts[..., 1] - a[1]) - (b[1] - a[1]) * (pts[..., 0] - a[0])
        s = np.sign(
            (b[0] - a[0]) * (quad[(k + 2) % 4][1] - a[1])
            - (b[1] - a[1]) * (quad[(k + 2) % 4][0] - a[0])
        )
        sign = s if s != 0 else (sign or 1.0)
        inside &= cross * sign >= 0
    img[y0 : y1 + 1, x0 : x1 + 1][inside] = color


def rasterise_poses(
    description: ArmbandDescription | TwoWheeledDescription,
    poses: np.ndarray,
    *,
    width: int = 320,
    height: int = 240,
) -> np.ndarray:
    """Draw one robot's link poses [L, 7] (xyz + quaternion xyzw) as an RGB frame [H, W, 3].

    ARMBAND: side view (x right, z up) of each plate's length × thickness rectangle, ground line
    at z = 0. TWOWHEELED: top view (x right, y up) of body and wheels.
    """
    poses = np.asarray(poses, dtype=np.float64)
    img = np.empty((height, width, 3), dtype=np.uint8)
    img[:] = _BG
    rot = quat_to_mats(poses[:, 3:])
    if hasattr(description, "shapes"):  # a model-file robot (sims.robots.modelfile)
        return _rasterise_shapes(description, poses, rot, img)
    if isinstance(description, ArmbandDescription):
        p = description.plate
        half = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]]) * np.array(
            [p.length / 2, 0.0, p.thickness / 2]
        )
        axes = (0, 2)
        centre = np.array([poses[:, 0].mean(), description.circumradius])
        span = 2.6 * description.circumradius + 1.0
        colors = [(50, 100, 215)] + [(215, 115, 40)] * (len(poses) - 1)
    else:
        d = description
        hl, hw = d.body_length / 2 + d.body_radius, d.body_radius
        wr, ww = d.wheel.radius, d.wheel.width / 2
        shapes = [np.array([[-hl, -hw, 0], [hl, -hw, 0], [hl, hw, 0], [-hl, hw, 0]])]
        shapes += [np.array([[-wr, -ww, 0], [wr, -ww, 0], [wr, ww, 0], [-wr, ww, 0]])] * 2
        axes = (0, 1)
        centre = poses[0, :2]
        span = 3.0
        colors = [(50, 125, 230), (40, 40, 40), (40, 40, 40)]
    scale = min(width, height) / span

    def to_px(xy: np.ndarray) -> np.ndarray:
        return np.stack(
            [
                (xy[:, 0] - centre[0]) * scale + width / 2,
                height / 2 - (xy[:, 1] - centre[1]) * scale,
            ],
            axis=1,
        )

    if isinstance(description, ArmbandDescription):
        gy = int(round(height / 2 + centre[1] * scale))
        if 0 <= gy < height:
            img[gy:, :] = (150, 150, 155)
    for i in range(len(poses)):
        local = half if isinstance(description, ArmbandDescription) else shapes[i]
        world = poses[i, :3] + local @ rot[i].T
        _fill_quad(img, to_px(world[:, axes]), colors[i])
    return img


def _rasterise_shapes(description: Any, poses: np.ndarray, rot: np.ndarray, img: np.ndarray) -> np.ndarray:
    """A model-file robot from the side (x right, z up): each shape's bounding rectangle, ground
    line at z = 0."""
    height, width = img.shape[:2]
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    rects = []
    for s in description.shapes:
        size = s.size
        if s.kind == "sphere":
            half = np.array([size[0]] * 3)
        elif s.kind in ("capsule", "cylinder"):
            half = np.array([size[0], size[0], size[1] + (size[0] if s.kind == "capsule" else 0.0)])
        else:
            half = np.array(size[:3])
        local = quat_to_mats(np.array(s.quat))
        pts = poses[s.link, :3] + (np.array(s.pos) + (corners * half) @ local.T) @ rot[s.link].T
        rects.append((pts[:, 0].min(), pts[:, 0].max(), pts[:, 2].min(), pts[:, 2].max(), s.rgba))
    if not rects:
        return img
    cx = float(poses[:, 0].mean())
    top = max(r[3] for r in rects)
    span = max(max(r[1] for r in rects) - min(r[0] for r in rects), top, 0.5) * 1.6
    scale = min(width, height) / span
    cz = top / 2

    def px(x: float, z: float) -> tuple[float, float]:
        return ((x - cx) * scale + width / 2, height / 2 - (z - cz) * scale)

    gy = int(round(px(0.0, 0.0)[1]))
    if 0 <= gy < height:
        img[gy:, :] = (150, 150, 155)
    for x0, x1, z0, z1, rgba in rects:
        quad = np.array([px(x0, z0), px(x1, z0), px(x1, z1), px(x0, z1)])
        color = tuple(int(round(255 * c)) for c in rgba[:3])
        _fill_quad(img, quad, color)  # type: ignore[arg-type]
    return img
