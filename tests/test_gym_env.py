"""Tests of the Gymnasium env: one class for every robot and engine."""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sims.gym_env import ENV_IDS, RobotEnv, register_envs

HAS_MUJOCO = importlib.util.find_spec("mujoco") is not None
ENGINES = [
    "pybullet",
    pytest.param("mujoco", marks=pytest.mark.skipif(not HAS_MUJOCO, reason="mujoco not installed")),
]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(
    ("robot", "kwargs"),
    [("armband", {"segments": 6}), ("twowheeled", {"arena": "plane"}), ("twowheeled", {})],
)
def test_check_env_and_spaces(robot: str, kwargs: dict, engine: str) -> None:
    env = RobotEnv(robot, engine=engine, max_steps=20, **kwargs)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (env.robot.n_motors,)
    assert env.observation_space.shape == (env.robot.n_sensors,)
    env.close()


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("robot", ["armband", "twowheeled"])
def test_same_seed_same_rollout_no_nan(robot: str, engine: str) -> None:
    def rollout() -> np.ndarray:
        env = RobotEnv(robot, engine=engine, max_steps=30)
        obs, _ = env.reset(seed=4)
        env.action_space.seed(0)
        out = [obs]
        truncated = False
        while not truncated:
            obs, r, terminated, truncated, info = env.step(env.action_space.sample())
            assert not terminated and np.isfinite(r) and np.all(np.isfinite(obs))
            out.append(obs)
        env.close()
        return np.stack(out)

    np.testing.assert_array_equal(rollout(), rollout())


@pytest.mark.parametrize(
    ("env_id", "engine"),
    [(i, e) if e == "pybullet" else pytest.param(i, e, marks=ENGINES[1].marks) for i, _, e in ENV_IDS],
)
def test_registered_and_render(env_id: str, engine: str) -> None:
    register_envs()
    kwargs = {"segments": 7} if "Armband" in env_id else {"arena": "plane"}
    env = gym.make(env_id, render_mode="rgb_array", max_steps=5, **kwargs)
    obs, _ = env.reset(seed=0)
    assert env.unwrapped.robot.engine == engine and obs.shape == env.observation_space.shape
    for _ in range(5):
        obs, reward, term, trunc, info = env.step(env.action_space.sample())
    assert trunc and not term and np.isfinite(reward) and "v" in info
    frame = env.render()
    assert frame.ndim == 3 and frame.std() > 1.0
    env.close()


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="robot"):
        RobotEnv("hexapod")
    with pytest.raises(ValueError, match="max_steps"):
        RobotEnv("armband", max_steps=0)
    with pytest.raises(ValueError, match="batch_size"):
        RobotEnv("armband", batch_size=2)
    with pytest.raises(ValueError, match="engine"):
        RobotEnv("armband", engine="ode")
