"""Gymnasium face of the robots: one robot (B = 1) as a ``gymnasium.Env``.

The observation is the wired sensor vector ``x`` (float32, [n], in [−2, 2]), the action the
motor vector ``y`` in [−1, 1]^m (float32; the robots compute in float64 inside), the reward the
speed ``v`` of :class:`~sims.robots.RobotState` (rolling speed for ARMBAND, forward speed for
TWOWHEELED) times the control step, i.e. the distance covered forward. Episodes never terminate;
they are truncated after ``max_steps`` control steps.

Ids (:data:`ENV_IDS`): ``gso/Armband-v0``, ``gso/TwoWheeled-v0`` (PyBullet) and
``gso/MujocoArmband-v0``, ``gso/MujocoTwoWheeled-v0`` (MuJoCo); keyword arguments of
``gym.make`` go to the robot. Importing this module registers them, so in a fresh interpreter::

    import gymnasium as gym
    env = gym.make("sims.gym_env:gso/Armband-v0", segments=6)   # Gymnasium imports the module

or ``import sims.gym_env`` and then ``gym.make("gso/Armband-v0")``. The package also declares
:func:`register_envs` under the ``gymnasium.envs`` entry point (``pyproject.toml``), which
Gymnasium's plugin loader before 1.0 called at ``import gymnasium``; Gymnasium 1.x does not
reads that entry point. One class for every robot and engine: ``RobotEnv(robot, engine=...)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sims._stdio import import_quietly, quiet_fds

if TYPE_CHECKING:
    from sims.robots import BatchedRobot

__all__ = ["RobotEnv", "register_envs", "ENV_IDS"]


class RobotEnv(gym.Env):
    """A single robot (any engine) as a Gymnasium environment.

    Args:
        robot: ``"armband"`` or ``"twowheeled"``.
        engine: ``"pybullet"`` or ``"mujoco"``.
        max_steps: Control steps (10 ms) per episode before truncation (≥ 1).
        render_mode: None or ``"rgb_array"``.
        **robot_kwargs: Passed to :class:`~sims.robots.Armband` / :class:`~sims.robots.TwoWheeled`
            (MuJoCo also takes ``integrator``; ``batch_size`` is fixed to 1).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        robot: str = "armband",
        engine: str = "pybullet",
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
            raise ValueError("batch_size is fixed to 1 in RobotEnv")
        from sims.robots import KINDS  # here: registering the ids imports no engine

        if engine == "pybullet":
            import_quietly("pybullet")  # its build banner, printed from C
        self.robot: BatchedRobot = KINDS[robot](engine=engine, **robot_kwargs)
        self.max_steps = max_steps
        self.render_mode = render_mode
        n, m = self.robot.n_sensors, self.robot.n_motors
        self.observation_space = spaces.Box(-2.0, 2.0, shape=(n,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        self._t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Rebuild the world; the robot's noise is seeded from ``self.np_random``."""
        super().reset(seed=seed)
        robot_seed = int(self.np_random.integers(0, 2**31 - 1))
        with quiet_fds(1):  # PyBullet prints argv[0]= from C when it connects
            x = self.robot.reset(seed=robot_seed)
        self._t = 0
        return self._obs(x[0].numpy()), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One 10 ms control step."""
        x = self.robot.step(np.asarray(action, dtype=np.float64)[None, :])
        s = self.robot.state()
        self._t += 1
        reward = float(s.v[0]) * self.robot.control_dt
        info = {"v": float(s.v[0]), "com": s.com[0].copy(), "omega_z": float(s.omega_z[0])}
        return self._obs(x[0].numpy()), reward, False, self._t >= self.max_steps, info

    @staticmethod
    def _obs(x: np.ndarray) -> np.ndarray:
        """The sensors as an observation: float32, clipped to the space's [−2, 2]."""
        return np.clip(x, -2.0, 2.0).astype(np.float32)

    def render(self) -> np.ndarray | None:
        """An RGB frame of the robot (``render_mode="rgb_array"``), else None."""
        if self.render_mode != "rgb_array":
            return None
        return self.robot.render(0)

    def close(self) -> None:
        """Release the engine."""
        self.robot.close()


#: Registered ids: (id, robot, engine).
ENV_IDS = (
    ("gso/Armband-v0", "armband", "pybullet"),
    ("gso/TwoWheeled-v0", "twowheeled", "pybullet"),
    ("gso/MujocoArmband-v0", "armband", "mujoco"),
    ("gso/MujocoTwoWheeled-v0", "twowheeled", "mujoco"),
)


def register_envs() -> None:
    """Register the ids of :data:`ENV_IDS` (idempotent; no engine is imported until one is made).

    Called when this module is imported, and by the plugin loader of Gymnasium < 1.0 through
    the ``gymnasium.envs`` entry point, which names the namespace itself (``gso``).
    """
    in_plugin = gym.envs.registration.current_namespace == "gso"
    for name, robot, engine in ENV_IDS:
        env_id = name.split("/", 1)[1] if in_plugin else name
        if name not in gym.registry:
            gym.register(
                id=env_id,
                entry_point="sims.gym_env:RobotEnv",
                kwargs={"robot": robot, "engine": engine},
                max_episode_steps=None,
            )


register_envs()
