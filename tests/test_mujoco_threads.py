"""MuJoCo batches as B data of one robot's model, stepped on a pool of threads (issue 28, "Every
core in one run"): the results do not depend on the number of threads, robot b of a batch is bit
for bit the robot alone in lane b, the threads are really used, and snapshot, external torques,
the speed cap and rendering address the right robot. Skipped as a whole without ``mujoco``."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")

from sims.robots import Armband, TwoWheeled  # noqa: E402
from sims.robots.engines.mujoco import machine_cores  # noqa: E402


def _rollout(robot: Any, ys: np.ndarray, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Sensor values [T+1, B, n] and link poses in each robot's frame [T+1, B, L, 7]."""
    xs = [robot.reset(seed=seed).numpy()]
    poses = [robot.state().link_poses]
    for y in ys:
        xs.append(robot.step(y).numpy())
        poses.append(robot.state().link_poses)
    return np.stack(xs), np.stack(poses)


def _commands(steps: int, bsz: int, m: int, seed: int = 2) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, bsz, m))


@pytest.mark.parametrize("kind", ["armband", "twowheeled"])
def test_threads_do_not_change_the_results(kind: str) -> None:
    """threads = 1, 2 and 3 give the same sensors and poses bit for bit (B = 5: uneven chunks)."""
    bsz = 5

    def make(threads: int) -> Any:
        if kind == "armband":
            return Armband(segments=6, batch_size=bsz, engine="mujoco", threads=threads)
        return TwoWheeled(batch_size=bsz, engine="mujoco", arena="obstacles", threads=threads)

    runs = []
    for threads in (1, 2, 3):
        robot = make(threads)
        assert robot.backend.threads == threads
        runs.append(_rollout(robot, _commands(60, bsz, robot.n_motors)))
        robot.close()
    for xs, poses in runs[1:]:
        np.testing.assert_array_equal(xs, runs[0][0])
        np.testing.assert_array_equal(poses, runs[0][1])
    assert np.abs(np.diff(runs[0][1][-1, :, 0, :2], axis=0)).max() > 1e-3  # the robots differ


def test_batched_equals_alone_exactly() -> None:
    """Robot b of a batch (seed s, two threads) is the robot alone in lane b (seed s + b) to the
    last bit: its own data of the same model, whatever its neighbours do."""
    bsz, m, seed = 3, 13, 5
    ys = _commands(150, bsz, m)
    batch = Armband(segments=m, batch_size=bsz, engine="mujoco", threads=2)
    xb, pb = _rollout(batch, ys, seed)
    batch.close()
    for b in range(bsz):
        alone = Armband(segments=m, lane_offset=b, engine="mujoco", threads=1)
        xa, pa = _rollout(alone, ys[:, b : b + 1], seed + b)
        alone.close()
        np.testing.assert_array_equal(xa[:, 0], xb[:, b])
        np.testing.assert_array_equal(pa[:, 0], pb[:, b])


def test_the_pool_steps_the_robots_on_several_threads() -> None:
    """threads = 2: mj_step runs on two threads (the calling one and one worker); threads = 1
    steps every robot in the calling thread and starts no pool; null means the machine's cores,
    never more than B."""
    seen: dict[int, set[int]] = {}

    def spy(robot: Any) -> set[int]:
        be, mj = robot.backend, robot.backend.mujoco
        idents: set[int] = set()

        class _Spy:
            def __getattr__(self, name: str) -> Any:
                return getattr(mj, name)

            @staticmethod
            def mj_step(model: Any, data: Any, nstep: int = 1) -> None:
                idents.add(threading.get_ident())
                mj.mj_step(model, data, nstep=nstep)

        be.mujoco = _Spy()
        return idents

    for threads in (1, 2):
        robot = Armband(segments=5, batch_size=4, engine="mujoco", threads=threads)
        robot.reset(seed=0)
        seen[threads] = spy(robot)
        for _ in range(3):
            robot.step(np.zeros((4, 5)))
        assert (robot.backend._pool is None) == (threads == 1)
        robot.close()
    assert seen[1] == {threading.get_ident()}
    assert len(seen[2]) == 2 and threading.get_ident() in seen[2]
    auto = Armband(segments=5, batch_size=64, engine="mujoco")
    assert auto.backend.threads == min(machine_cores(), 64)
    assert Armband(segments=5, batch_size=2, engine="mujoco", threads=8).backend.threads == 2
    auto.close()


def test_snapshot_external_torques_and_speed_cap_per_robot() -> None:
    """Save/restore of a threaded batch resumes bit for bit; a torque on robot 1 and a speed cap
    acting on it leave robot 0 exactly as alone."""
    bsz, m = 2, 13
    ys = _commands(40, bsz, m, seed=7)
    robot = Armband(segments=m, batch_size=bsz, engine="mujoco", threads=2, speed_cap=1.0)
    robot.reset(seed=1)
    for y in ys[:20]:
        robot.step(y)
    snap = robot.get_physics_state()
    xa = [robot.step(y).numpy() for y in ys[20:]]
    robot.set_physics_state(snap)
    xb = [robot.step(y).numpy() for y in ys[20:]]
    np.testing.assert_array_equal(np.stack(xa), np.stack(xb))
    robot.close()

    torque = np.zeros((bsz, m, 3))
    torque[1, :, 1] = 3.0  # roll robot 1 hard about the ring axis
    pushed = Armband(segments=m, batch_size=bsz, engine="mujoco", threads=2, speed_cap=1.0)
    pushed.reset(seed=1)
    pushed.apply_external(torque)
    for y in ys:
        pushed.step(y)
    alone = Armband(segments=m, engine="mujoco", speed_cap=1.0)
    alone.reset(seed=1)
    for y in ys:
        alone.step(y[:1])
    assert pushed.speed_cap_hits[1] > 0 and pushed.speed_cap_hits[0] == alone.speed_cap_hits[0]
    np.testing.assert_array_equal(pushed.state().link_poses[0], alone.state().link_poses[0])
    assert np.abs(pushed.state().com[1] - alone.state().com[0]).max() > 0.01
    pushed.close()
    alone.close()


def test_render_looks_at_the_robot_asked_for() -> None:
    """Each data holds one robot: render(b) draws robot b's data (found from the camera target,
    robot b's centre of mass), not robot 0's."""
    robot = Armband(segments=13, batch_size=3, engine="mujoco", threads=2)
    robot.reset(seed=0)
    ys = _commands(80, 3, 13)
    for y in ys:
        robot.step(y)
    st = robot.state()
    for b in range(3):
        assert robot.backend._robot_at(st.com[b] + robot.origins[b]) == b
    frame = robot.render(2, width=64, height=48)
    assert frame.shape == (48, 64, 3) and robot.render_backend in ("mujoco", "raster")
    robot.close()


@pytest.mark.parametrize("bad", [0, -1, 2000, 1.5, "two", True])
def test_bad_threads_is_one_line_naming_the_key(bad: Any) -> None:
    with pytest.raises(ValueError, match=r"^threads must be null \(one per core of the machine\) "
                                         r"or an integer in \[1, 1024\], got ") as err:
        Armband(segments=5, engine="mujoco", threads=bad)
    assert "\n" not in str(err.value)
