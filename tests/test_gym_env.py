"""Tests of the Gymnasium env: one class for every robot and engine, made by id."""

from __future__ import annotations

import importlib.metadata
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sims.gym_env import ENV_IDS, RobotEnv, register_envs

REPO = Path(__file__).resolve().parent.parent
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
    assert env.observation_space.dtype == env.action_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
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
    register_envs()  # idempotent (importing sims.gym_env registered the ids)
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


ALL_IDS = [i if e == "pybullet" else pytest.param(i, marks=ENGINES[1].marks) for i, _, e in ENV_IDS]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_check_env_by_id(env_id: str) -> None:
    kwargs = {"segments": 5} if "Armband" in env_id else {"arena": "plane"}
    env = gym.make(env_id, max_steps=10, **kwargs)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_made_by_id_in_a_fresh_interpreter() -> None:
    """No registration by hand: Gymnasium imports the module named in the id."""
    code = ("import gymnasium as gym\n"
            "env = gym.make('sims.gym_env:gso/TwoWheeled-v0', arena='plane', max_steps=3)\n"
            "obs, _ = env.reset(seed=0)\n"
            "print('ok', obs.dtype, env.spec.id)\n")
    env = dict(os.environ, PYTHONPATH=f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                       cwd=REPO.parent, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "ok float32 gso/TwoWheeled-v0\n"  # and no PyBullet banner, no argv[0]=
    assert "pybullet build time" not in r.stderr


#: The ids register_envs registers: name -> (robot, engine).
WANT_IDS = {
    "gso/Armband-v0": ("armband", "pybullet"),
    "gso/TwoWheeled-v0": ("twowheeled", "pybullet"),
    "gso/MujocoArmband-v0": ("armband", "mujoco"),
    "gso/MujocoTwoWheeled-v0": ("twowheeled", "mujoco"),
}


@pytest.mark.parametrize("plugin", [False, True])
def test_entry_point_declared(plugin: bool) -> None:
    """pyproject.toml declares register_envs under ``gymnasium.envs``; the install (``make
    install``, editable from pyproject.toml) lists exactly that entry point, and loading and
    calling it registers every id, as Gymnasium's plugin loader does (inside the ``gso``
    namespace) and as the import does (outside it)."""
    tomllib = pytest.importorskip("tomllib" if sys.version_info >= (3, 11) else "tomli")
    from gymnasium.envs.registration import namespace

    eps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]
    assert eps["gymnasium.envs"] == {"gso": "sims.gym_env:register_envs"}
    (ep,) = [e for e in importlib.metadata.entry_points(group="gymnasium.envs") if e.name == "gso"]
    assert ep.value == "sims.gym_env:register_envs"
    assert {name: (robot, engine) for name, robot, engine in ENV_IDS} == WANT_IDS
    saved = {name: gym.registry.pop(name) for name in WANT_IDS}
    try:
        if plugin:
            with namespace("gso"):
                ep.load()()
        else:
            ep.load()()
        for name, (robot, engine) in WANT_IDS.items():
            spec = gym.registry[name]
            assert spec.entry_point == "sims.gym_env:RobotEnv", name
            assert spec.kwargs == {"robot": robot, "engine": engine}, name
    finally:
        gym.registry.update(saved)


def test_rl_loop_smoke() -> None:
    """A standard Gymnasium loop (wrappers, episodes, a simple linear policy updated from the
    reward) runs on TWOWHEELED: finite float32 observations, rewards, truncation at max_steps."""
    from gymnasium.wrappers import RecordEpisodeStatistics

    env = RecordEpisodeStatistics(gym.make("gso/TwoWheeled-v0", arena="plane", max_steps=50))
    rng = np.random.default_rng(0)
    n, m = env.observation_space.shape[0], env.action_space.shape[0]
    W = np.zeros((m, n), dtype=np.float32)
    returns = []
    for episode in range(3):
        obs, _ = env.reset(seed=episode)
        noise = rng.normal(0.0, 0.3, size=W.shape).astype(np.float32)
        done = False
        while not done:
            action = np.clip((W + noise) @ obs + 0.5, -1.0, 1.0).astype(np.float32)
            assert env.action_space.contains(action)
            obs, reward, terminated, truncated, info = env.step(action)
            assert obs.dtype == np.float32 and np.isfinite(reward)
            done = terminated or truncated
        returns.append(info["episode"]["r"])
        assert info["episode"]["l"] == 50
        W += 0.1 * float(info["episode"]["r"]) * noise  # a hill-climbing step
    assert np.all(np.isfinite(returns))
    env.close()
