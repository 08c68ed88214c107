"""Frames of the MuJoCo robots: MuJoCo's offscreen renderer, or a numpy rasterisation.

:func:`render_frame` tries ``mujoco.Renderer`` (headless through ``MUJOCO_GL=egl``, set as the
default by this package, or ``osmesa``); where no OpenGL context can be made it falls back to
:func:`rasterise_poses`, a flat drawing of the link poses (side view of a ring, top view of a
TWOWHEELED), so a frame is never blank.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import numpy as np

from ..armband import _quat_to_mats
from ..description import ArmbandDescription, TwoWheeledDescription

__all__ = ["render_frame", "rasterise_poses", "gl_backend"]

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
    rot = _quat_to_mats(poses[:, 3:])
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


def gl_backend() -> str:
    """The OpenGL platform ``mujoco`` chose when it was imported (``MUJOCO_GL``), or ``"none"``.

    MuJoCo fixes it at import; a GLFW context without a display aborts the process (no Python
    exception), so :func:`render_frame` only asks for one where it can exist.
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


def render_frame(
    robot: Any,
    b: int = 0,
    *,
    width: int = 320,
    height: int = 240,
    azimuth: float = 90.0,
    elevation: float = -20.0,
) -> np.ndarray:
    """An RGB frame [H, W, 3] uint8 of robot ``b`` of a MuJoCo robot's world.

    Uses MuJoCo's offscreen renderer (camera on robot b's centre of mass); falls back to
    :func:`rasterise_poses` where no OpenGL context is available (``robot.render_backend`` then
    reads ``"raster"``).

    Raises:
        ValueError: If ``b`` is not a robot of the batch or the size is not 16 … 640 × 16 … 480.
    """
    if isinstance(b, bool) or not isinstance(b, int) or not 0 <= b < robot.batch_size:
        raise ValueError(f"b must be an integer in [0, {robot.batch_size}), got {b!r}")
    if not (16 <= int(width) <= 640 and 16 <= int(height) <= 480):
        raise ValueError(f"width, height must be in 16…640 × 16…480, got {width} × {height}")
    state = robot.state()
    robot.render_backend = getattr(robot, "render_backend", None)
    if getattr(robot, "render_backend", None) != "raster" and gl_backend() != "none":
        try:
            mj = robot.mujoco
            key = (int(width), int(height))
            cache = robot.__dict__.setdefault("_renderers", {})
            if key not in cache:
                cache[key] = mj.Renderer(robot.model, height=int(height), width=int(width))
            renderer = cache[key]
            cam = mj.MjvCamera()
            cam.lookat[:] = state.com[b]
            desc = robot.description
            cam.distance = (
                2.2 * desc.circumradius + 2.5 if isinstance(desc, ArmbandDescription) else 3.0
            )
            cam.azimuth, cam.elevation = azimuth, elevation
            renderer.update_scene(robot.data, camera=cam)
            frame = np.asarray(renderer.render(), dtype=np.uint8).copy()
            robot.render_backend = "mujoco"
            if frame.std() > 0:
                return frame
        except Exception:  # noqa: BLE001 - any GL failure: draw the poses instead
            robot.render_backend = "raster"
    return rasterise_poses(robot.description, state.link_poses[b], width=width, height=height)
