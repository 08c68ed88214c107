"""The MuJoCo robots as Gymnasium environments (``gso/MujocoArmband-v0``, ``gso/MujocoTwoWheeled-v0``).

Same observation, action, reward and info as :class:`sims.gym_env.RobotEnv`; only the engine and the
renderer differ.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sims.gym_env import RobotEnv

from .armband import MujocoArmband
from .twowheeled import MujocoTwoWheeled

__all__ = ["MujocoRobotEnv", "register_mujoco_envs"]


class MujocoRobotEnv(RobotEnv):
    """A single MuJoCo robot as a Gymnasium environment.

    Args:
        robot: ``"armband"`` or ``"twowheeled"``.
        max_steps: Control steps (10 ms) per episode before truncation (≥ 1).
        render_mode: None or ``"rgb_array"``.
        **robot_kwargs: Passed to :class:`MujocoArmband` / :class:`MujocoTwoWheeled`
            (``batch_size`` is fixed to 1).
    """

    def __init__(  # noqa: D107 - documented on the class
        self,
        robot: str = "armband",
        max_steps: int = 1000,
        render_mode: str | None = None,
        **robot_kwargs: Any,
    ) -> None:
        if robot not in ("armband", "twowheeled"):
            raise ValueError(f"robot must be 'armband' or 'twowheeled', got {robot!r}")
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 1:
            raise ValueError(f"max_steps must be an integer ≥ 1, got {max_steps!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if "batch_size" in robot_kwargs:
            raise ValueError("batch_size is fixed to 1 in MujocoRobotEnv")
        cls = MujocoArmband if robot == "armband" else MujocoTwoWheeled
        self.robot = cls(**robot_kwargs)
        self.max_steps = max_steps
        self.render_mode = render_mode
        n, m = self.robot.n_sensors, self.robot.n_motors
        self.observation_space = spaces.Box(-2.0, 2.0, shape=(n,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float64)
        self._t = 0

    def render(self) -> np.ndarray | None:
        """An RGB frame of the robot (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        from .render import render_frame

        return render_frame(self.robot)


def register_mujoco_envs() -> None:
    """Register ``gso/MujocoArmband-v0`` and ``gso/MujocoTwoWheeled-v0`` (idempotent)."""
    for env_id, robot in (
        ("gso/MujocoArmband-v0", "armband"),
        ("gso/MujocoTwoWheeled-v0", "twowheeled"),
    ):
        if env_id not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="sims.robots.mujoco.gym_env:MujocoRobotEnv",
                kwargs={"robot": robot},
            )
