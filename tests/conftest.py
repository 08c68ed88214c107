"""Shared fixtures: the conf/ directory, a compose helper and a small fake robot.

The fake robot implements :class:`sims.robots.protocol.RobotLike` with trivial dynamics, so the
runner's loop, outputs and measures can be tested in milliseconds per simulated second.
"""

from __future__ import annotations

import os

# MuJoCo fixes its OpenGL platform when mujoco is first imported, and a test module's collection
# may import it (pytest.importorskip) before any engine code runs: headless EGL for every test.
os.environ.setdefault("MUJOCO_GL", "egl")
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

import sims.runner.config  # noqa: F401  (registers the schemas)
from sims.robots.description import armband_description, twowheeled_description
from sims.robots.protocol import RobotState

REPO = Path(__file__).resolve().parent.parent
CONF = REPO / "conf"

if os.environ.get("PYTEST_XDIST_WORKER"):
    # `make test` runs one worker per core (pytest -n auto): one torch thread each.
    torch.set_num_threads(1)


class FakeRobot:
    """B point robots: sensors follow the motors, v = mean(y), the centre drifts along x."""

    control_dt = 0.01

    def __init__(self, segments: int = 4, batch_size: int = 1, wheeled: bool = False) -> None:
        self.batch_size = batch_size
        self.n_sensors = self.n_motors = 2 if wheeled else segments
        self.segment_length: float | None = None if wheeled else 0.4
        self.description = twowheeled_description() if wheeled else armband_description(segments)
        self.arena_bounds: tuple[float, float, float, float] | None = \
            (-5.0, 5.0, -5.0, 5.0) if wheeled else None
        self.speed_cap_hits = np.zeros(batch_size, dtype=np.int64)  # no cap: never grows
        self._x = torch.zeros(batch_size, self.n_sensors, dtype=torch.float64)
        self._com = np.zeros((batch_size, 3))
        self._v = np.zeros(batch_size)
        self._rng = np.random.default_rng(0)

    @property
    def origins(self) -> np.ndarray:
        """Robot b's frame sits at (10 b, 0, 0) in the world; positions are reported in it."""
        return np.stack([np.array([10.0 * b, 0.0, 0.0]) for b in range(self.batch_size)])

    def reset(self, seed: int | None = 0) -> torch.Tensor:
        self._rng = np.random.default_rng(seed)
        self._x.zero_()
        self._com[:] = 0.0
        return self._x.clone()

    def step(self, y: torch.Tensor | np.ndarray) -> torch.Tensor:
        noise = torch.as_tensor(self._rng.uniform(-0.05, 0.05, self._x.shape))
        self._x = 0.75 * torch.as_tensor(y) + 0.25 * self._x + noise
        self._v = torch.as_tensor(y).mean(-1).numpy().copy()
        self._com[:, 0] += self._v * self.control_dt
        self._com[:, 1] = 0.1 * np.sin(self._com[:, 0])
        return self._x.clone()

    def state(self) -> RobotState:
        B = self.batch_size
        vel = np.zeros((B, 3))
        vel[:, 0] = self._v
        return RobotState(
            com=self._com.copy(), com_vel=vel, v=self._v.copy(), omega_z=0.5 * self._v,
            heading=np.zeros(B), link_poses=np.zeros((B, 1, 7)), closure_gap=np.zeros(B),
        )

    def close(self) -> None:
        pass


cs = ConfigStore.instance()
cs.store(group="robot", name="fake_ring", node={"_target_": "conftest.FakeRobot", "segments": 4})
cs.store(
    group="robot", name="fake_wheeled",
    node={"_target_": "conftest.FakeRobot", "wheeled": True},
)


@pytest.fixture
def compose_cfg() -> Callable[..., DictConfig]:
    """``compose_cfg("experiment=fig4", ...)`` -> the composed config (with the hydra node)."""

    def _compose(*overrides: str, hydra: bool = True) -> DictConfig:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            return compose(config_name="config", overrides=list(overrides), return_hydra_config=hydra)

    return _compose
