"""Geometry of the link poses, shared by the robots, the renderers and the runner (numpy only):
rotation matrices of quaternions and the camera framing of a robot."""

from __future__ import annotations

import numpy as np

from .description import ArmbandDescription, TwoWheeledDescription

__all__ = ["quat_to_mats", "view_distance", "default_yaw"]


def _quat_basis() -> np.ndarray:
    """C [16, 9] with ``R.flat = (q ⊗ q).flat @ C`` for a unit quaternion q = (x, y, z, w)."""
    c = np.zeros((4, 4, 3, 3))
    x, y, z, w = range(4)
    for i, sign in ((x, 1), (y, -1), (z, -1), (w, 1)):
        c[i, i, 0, 0] = sign
    for i, sign in ((x, -1), (y, 1), (z, -1), (w, 1)):
        c[i, i, 1, 1] = sign
    for i, sign in ((x, -1), (y, -1), (z, 1), (w, 1)):
        c[i, i, 2, 2] = sign
    for (a, b), (i, j), sign in (
        ((x, y), (0, 1), 1), ((z, w), (0, 1), -1), ((x, z), (0, 2), 1), ((y, w), (0, 2), 1),
        ((x, y), (1, 0), 1), ((z, w), (1, 0), 1), ((y, z), (1, 2), 1), ((x, w), (1, 2), -1),
        ((x, z), (2, 0), 1), ((y, w), (2, 0), -1), ((y, z), (2, 1), 1), ((x, w), (2, 1), 1),
    ):
        c[a, b, i, j] = c[b, a, i, j] = sign
    return c.reshape(16, 9)


_QUAT_BASIS = _quat_basis()


def quat_to_mats(q: np.ndarray) -> np.ndarray:
    """Rotation matrices [..., 3, 3] of unit quaternions [..., 4] (xyzw), one matrix product."""
    outer = (q[..., :, None] * q[..., None, :]).reshape(q.shape[:-1] + (16,))
    return (outer @ _QUAT_BASIS).reshape(q.shape[:-1] + (3, 3))


def view_distance(description: ArmbandDescription | TwoWheeledDescription) -> float:
    """Camera distance that frames the robot, m."""
    if isinstance(description, ArmbandDescription):
        return 2.2 * description.circumradius + 2.5
    extent = getattr(description, "extent", None)  # a model-file robot (sims.robots.modelfile)
    return 3.0 if extent is None else 2.5 * float(extent) + 1.5


def default_yaw(description: ArmbandDescription | TwoWheeledDescription) -> float:
    """ARMBAND: look along the ring axis (the ring's profile); TWOWHEELED: from behind-left."""
    return 0.0 if isinstance(description, ArmbandDescription) else 30.0
