"""Tests of the Gymnasium wrapper."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sims.gym_env import RobotEnv, register_envs


@pytest.mark.parametrize(
    ("robot", "kwargs"), [("armband", {"segments": 6}), ("twowheeled", {"arena": "plane"})]
)
def test_check_env_and_spaces(robot: str, kwargs: dict) -> None:
    env = RobotEnv(robot, max_steps=20, **kwargs)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (env.robot.n_motors,)
    assert env.observation_space.shape == (env.robot.n_sensors,)
    env.close()


@pytest.mark.parametrize("robot", ["armband", "twowheeled"])
def test_same_seed_same_rollout_no_nan(robot: str) -> None:
    def rollout() -> np.ndarray:
        env = RobotEnv(robot, max_steps=30)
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


def test_registered_and_render() -> None:
    register_envs()
    env = gym.make("gso/TwoWheeled-v0", render_mode="rgb_array", arena="plane")
    env.reset(seed=0)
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
