"""Headless rendering of the robots (PyBullet's TinyRenderer) to images, GIFs and MP4s.

Two sources:

- live: :func:`render_live` grabs a frame of a robot's own world (arena included) from its
  engine (:meth:`sims.robots.BatchedRobot.render`);
  :func:`record_live` steps a robot under a policy and writes the frames to a file.
- recorded: :class:`PoseRenderer` draws link poses (``RobotState.link_poses[b]``, one [L, 7] array
  per frame) in a visual-only world built from the robot's description;
  :func:`render_poses` turns a recorded run [T, L, 7] into a GIF or MP4.

The parts a robot needs to draw itself live below it, in :mod:`sims.robots` (the renderer
imports the robots, never the other way), and are importable from here too:
:func:`camera_image` (PyBullet's TinyRenderer, :mod:`sims.robots.engines.pybullet`),
:func:`rasterise_poses` (:mod:`sims.robots.raster`), :func:`view_distance` and
:func:`default_yaw` (:mod:`sims.robots.geometry`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from sims.robots.description import ArmbandDescription, TwoWheeledDescription
from sims.robots.engines.pybullet import camera_image
from sims.robots.geometry import default_yaw, view_distance
from sims.robots.raster import rasterise_poses

__all__ = [
    "PoseRenderer",
    "camera_image",
    "render_live",
    "record_live",
    "render_poses",
    "save_image",
    "rasterise_poses",
    "default_yaw",
    "view_distance",
]

Description = ArmbandDescription | TwoWheeledDescription


def render_live(
    robot: Any,
    b: int = 0,
    *,
    width: int = 320,
    height: int = 240,
    yaw: float | None = None,
    pitch: float = -20.0,
) -> np.ndarray:
    """A still image of robot ``b`` in its own world (any engine); the camera looks at its centre
    of mass (:meth:`sims.robots.BatchedRobot.render`)."""
    frame: np.ndarray = robot.render(b, width=width, height=height, yaw=yaw, pitch=pitch)
    return frame


def save_image(frame: np.ndarray, path: str | Path) -> Path:
    """Write one frame (PNG, JPG …, by suffix)."""
    path = Path(path)
    imageio.imwrite(path, frame)
    return path


def _write_video(frames: list[Any], path: str | Path, fps: float) -> Path:
    path = Path(path)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
    elif path.suffix.lower() == ".mp4":
        imageio.mimsave(path, frames, fps=fps)  # needs imageio-ffmpeg
    else:
        raise ValueError(f"path must end in .gif or .mp4, got {str(path)!r}")
    return path


def record_live(
    robot: Any,
    policy: Callable[[int, np.ndarray], np.ndarray],
    steps: int,
    path: str | Path,
    *,
    every: int = 4,
    b: int = 0,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
) -> Path:
    """Reset ``robot``, run ``policy(t, x) -> y`` for ``steps`` control steps, write frames of
    robot ``b`` every ``every`` steps to ``path`` (.gif or .mp4, 100/every frames per second)."""
    if steps < 1 or every < 1:
        raise ValueError(f"steps and every must be ≥ 1, got {steps}, {every}")
    x = robot.reset(seed=seed).numpy()
    frames = [render_live(robot, b, width=width, height=height)]
    for t in range(steps):
        x = robot.step(policy(t, x)).numpy()
        if (t + 1) % every == 0:
            frames.append(render_live(robot, b, width=width, height=height))
    return _write_video(frames, path, fps=1.0 / (robot.control_dt * every))


class PoseRenderer:
    """Draws recorded link poses of one robot in a visual-only world (ground grid + links).

    Args:
        description: The robot's description (shapes of the links).
        width: Image width, px.
        height: Image height, px.
    """

    def __init__(self, description: Description, *, width: int = 320, height: int = 240) -> None:
        self.description = description
        self.width = width
        self.height = height
        self.client = BulletClient(connection_mode=pybullet.DIRECT)
        c = self.client
        # ground: a checkerboard of flat tiles, so motion is visible
        for i in range(-10, 10):
            for j in range(-4, 4):
                col = [0.75, 0.75, 0.75, 1] if (i + j) % 2 else [0.55, 0.55, 0.6, 1]
                vis = c.createVisualShape(
                    pybullet.GEOM_BOX, halfExtents=[0.5, 0.5, 0.005], rgbaColor=col
                )
                c.createMultiBody(0.0, -1, vis, basePosition=[i + 0.5, j + 0.5, -0.005])
        self._tiles_origin = np.zeros(2)
        self._links: list[tuple[int, np.ndarray, np.ndarray]] = []
        if isinstance(description, ArmbandDescription):
            p = description.plate
            he = [p.length / 2, p.width / 2, p.thickness / 2]
            for n in range(description.segments):
                rgba = [0.2, 0.4, 0.85, 1] if n == 0 else [0.85, 0.45, 0.15, 1]
                vis = c.createVisualShape(pybullet.GEOM_BOX, halfExtents=he, rgbaColor=rgba)
                self._links.append(
                    (c.createMultiBody(0.0, -1, vis), np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
                )
        else:
            d = description
            along_x = np.array(c.getQuaternionFromEuler([0.0, math.pi / 2, 0.0]))
            along_y = np.array(c.getQuaternionFromEuler([math.pi / 2, 0.0, 0.0]))
            vis = c.createVisualShape(
                pybullet.GEOM_CAPSULE,
                radius=d.body_radius,
                length=d.body_length,
                rgbaColor=[0.2, 0.5, 0.9, 1],
            )
            self._links.append(
                (c.createMultiBody(0.0, -1, vis), np.array([0.0, 0.0, d.body_lift]), along_x)
            )
            for _ in range(2):
                vis = c.createVisualShape(
                    pybullet.GEOM_CYLINDER,
                    radius=d.wheel.radius,
                    length=d.wheel.width,
                    rgbaColor=[0.15, 0.15, 0.15, 1],
                )
                self._links.append((c.createMultiBody(0.0, -1, vis), np.zeros(3), along_y))

    def frame(
        self, poses: np.ndarray, *, yaw: float | None = None, pitch: float = -20.0
    ) -> np.ndarray:
        """Draw one frame of link poses [L, 7] (position + quaternion xyzw)."""
        yaw = default_yaw(self.description) if yaw is None else yaw
        poses = np.asarray(poses, dtype=np.float64)
        if poses.shape != (len(self._links), 7):
            raise ValueError(f"poses must have shape [{len(self._links)}, 7], got {poses.shape}")
        c = self.client
        target = poses[:, :3].mean(axis=0)
        shift = np.floor(target[:2])  # move the world, not the tiles: draw relative to the tile
        for (body, off, orn), pose in zip(self._links, poses, strict=True):
            pos, q = c.multiplyTransforms(
                pose[:3].tolist(), pose[3:].tolist(), off.tolist(), orn.tolist()
            )
            pos = [pos[0] - shift[0], pos[1] - shift[1], pos[2]]
            c.resetBasePositionAndOrientation(body, pos, q)
        tgt = np.array([target[0] - shift[0], target[1] - shift[1], max(target[2], 0.3)])
        return camera_image(
            c,
            tgt,
            view_distance(self.description),
            width=self.width,
            height=self.height,
            yaw=yaw,
            pitch=pitch,
        )

    def close(self) -> None:
        """Disconnect the display client."""
        try:
            self.client.disconnect()
        except pybullet.error:
            pass


def render_poses(
    description: Description,
    poses: np.ndarray,
    path: str | Path,
    *,
    fps: float = 25.0,
    width: int = 320,
    height: int = 240,
) -> Path:
    """Write a recorded run (link poses [T, L, 7], one per frame) to a GIF or MP4."""
    poses = np.asarray(poses)
    if poses.ndim != 3 or poses.shape[0] < 1:
        raise ValueError(f"poses must have shape [T, L, 7] with T ≥ 1, got {poses.shape}")
    r = PoseRenderer(description, width=width, height=height)
    try:
        frames = [r.frame(p) for p in poses]
    finally:
        r.close()
    return _write_video(frames, path, fps)
