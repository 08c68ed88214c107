"""Tests of headless rendering."""

from __future__ import annotations

import importlib.util

import imageio.v2 as imageio
import numpy as np
import pytest

from sims.render import PoseRenderer, record_live, render_live, render_poses, save_image
from sims.robots import Armband, TwoWheeled


def non_blank(frame: np.ndarray) -> bool:
    """More than a flat background: robot colours present and real contrast."""
    return frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 10.0


@pytest.mark.parametrize(
    "engine",
    ["pybullet", pytest.param("mujoco", marks=pytest.mark.skipif(
        importlib.util.find_spec("mujoco") is None, reason="mujoco not installed"))],
)
@pytest.mark.parametrize("kind", ["armband", "twowheeled"])
def test_still_frames_non_blank(kind: str, engine: str, tmp_path) -> None:
    robot = Armband(segments=13, engine=engine) if kind == "armband" else TwoWheeled(engine=engine)
    robot.reset(seed=0)
    for _ in range(20):
        robot.step(np.zeros((1, robot.n_motors)))
    live = render_live(robot)
    assert non_blank(live)
    pr = PoseRenderer(robot.description)
    drawn = pr.frame(robot.state().link_poses[0])
    pr.close()
    assert non_blank(drawn)
    # the robot itself is in the picture: the image changes when the robot is drawn elsewhere
    poses = robot.state().link_poses[0].copy()
    poses[:, 2] += 50.0
    pr = PoseRenderer(robot.description)
    empty = pr.frame(poses)
    pr.close()
    assert np.abs(drawn.astype(int) - empty.astype(int)).sum() > 1000
    save_image(live, tmp_path / "still.png")
    assert (tmp_path / "still.png").stat().st_size > 1000
    robot.close()


def test_gif_from_recorded_poses_and_live(tmp_path) -> None:
    robot = Armband(segments=13)
    robot.reset(seed=0)
    poses = []
    for t in range(40):
        robot.step(np.sin(0.1 * t + np.arange(13))[None])
        if t % 10 == 0:
            poses.append(robot.state().link_poses[0])
    path = render_poses(
        robot.description, np.stack(poses), tmp_path / "run.gif", width=96, height=72
    )
    frames = imageio.mimread(path)
    assert len(frames) == 4
    path = record_live(
        robot,
        lambda t, x: np.zeros((1, 13)),
        8,
        tmp_path / "live.gif",
        every=4,
        width=64,
        height=48,
    )
    assert len(imageio.mimread(path)) == 3
    with pytest.raises(ValueError, match="path"):
        render_poses(robot.description, np.stack(poses), tmp_path / "run.avi")
    robot.close()
