"""``workers=N``: a batch split over worker processes writes what one process writes
(sims/runner/workers.py, docs/running.md "Every core in one run: workers")."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sims.runner import checkpoint as ck
from sims.runner import workers as W
from sims.runner.cli import run
from sims.runner.config import ConfigError

#: Fields of metrics.json that are wall-clock measurements, not results.
TIMING = {"wall_seconds", "realtime_factor"}

#: B = 4 ARMBAND rings of m = 5 for 3 s, guided (k = 1), a checkpoint every simulated second.
RUN = ("robot=armband", "robot.segments=5", "batch_size=4", "duration=3", "figure_every=0",
       "checkpoint_every=1", "teacher.k=1", "guidance.gamma=0.003", "progress=false")


def gso_run(*args: str, cwd: Path) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    return subprocess.Popen([sys.executable, "-m", "sims.runner", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stopped_workers(d: Path, lanes=((0, 1), (2, 3))) -> list[int]:
    """The workers of a split run in ``d`` whose first robot was interrupted (not finished)."""
    return [i for i, (lo, _) in enumerate(lanes) if ck.finished_status(d / f"b{lo}") is None]


def tb_scalars(tb: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of a TensorBoard dir (step, value), without the wall-clock ones."""
    acc = EventAccumulator(str(tb), size_guidance={"scalars": 0})
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]
            if not any(tag.endswith(t) for t in TIMING)}


def assert_same_robots(a: Path, b: Path, B: int) -> None:
    """Robot by robot: config.yaml byte for byte, metrics.json but its timing fields,
    timeseries.npz array for array, the TensorBoard scalars value for value."""
    for i in range(B):
        da, db = a / f"b{i}", b / f"b{i}"
        assert (da / "config.yaml").read_bytes() == (db / "config.yaml").read_bytes(), i
        ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (da, db))
        assert list(ma) == list(mb)
        assert {k: v for k, v in ma.items() if k not in TIMING} == \
            {k: v for k, v in mb.items() if k not in TIMING}, i
        za, zb = np.load(da / "timeseries.npz"), np.load(db / "timeseries.npz")
        assert sorted(za.files) == sorted(zb.files)
        for key in za.files:
            np.testing.assert_array_equal(za[key], zb[key], err_msg=f"b{i} {key}")
        assert tb_scalars(da / "tb") == tb_scalars(db / "tb"), i


@pytest.fixture(scope="module")
def one_process(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The reference: each engine's batch in one process (workers=1), composed once."""
    from hydra import compose, initialize_config_dir

    out = {}
    root = tmp_path_factory.mktemp("one_process")
    for engine in ("pybullet", "mujoco"):
        if engine == "mujoco" and not _has_mujoco():
            continue
        with initialize_config_dir(config_dir=str(_conf()), version_base="1.3"):
            cfg = compose(config_name="config", overrides=[*RUN, f"robot.engine={engine}", "workers=1"])
        run(cfg, root / engine)
        assert not (root / engine / W.WORKERS_DIR).exists()
        out[engine] = root / engine
    return out


def _conf() -> Path:
    return Path(__file__).resolve().parent.parent / "conf"


def _has_mujoco() -> bool:
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_a_split_batch_writes_what_one_process_writes(compose_cfg, one_process, tmp_path: Path,
                                                      engine: str, capsys) -> None:
    """B = 4 on 2 workers (lanes 0-1, 2-3): every robot's files as with workers=1, the
    checkpoints in workers/<i>/, the same last lines."""
    if engine not in one_process:
        pytest.skip("mujoco is not installed")
    capsys.readouterr()
    m0 = run(compose_cfg(*RUN, f"robot.engine={engine}", "workers=2", hydra=False), tmp_path)
    printed = capsys.readouterr().out
    assert "gso-run: 4 robots on 2 worker processes (lanes 0-1, 2-3)" in printed
    assert_same_robots(one_process[engine], tmp_path, 4)
    assert m0 == json.loads((tmp_path / "b0" / "metrics.json").read_text())
    assert json.loads((tmp_path / "b3" / "metrics.json").read_text())["batch_index"] == 3
    assert [p.name for p in sorted((tmp_path / W.WORKERS_DIR).iterdir())] == ["0", "1", W.SPLIT_FILE]
    for i in (0, 1):
        assert (tmp_path / W.WORKERS_DIR / str(i) / ck.CHECKPOINT).is_file()
    assert printed.rstrip().splitlines()[-1].startswith("gso-run: completed (robot 0 of 4)")
    assert ck.finished_status(tmp_path) == "completed"


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A split PyBullet run stopped with SIGINT (to the parent) once both workers have
    checkpointed (t >= 1 s)."""
    d = tmp_path_factory.mktemp("interrupted") / "run"
    p = gso_run(*RUN, "robot.engine=pybullet", "workers=2", f"hydra.run.dir={d}", cwd=d.parent)
    try:
        deadline = time.monotonic() + 300
        while not all((d / W.WORKERS_DIR / str(i) / ck.CHECKPOINT).is_file() for i in (0, 1)):
            assert p.poll() is None and time.monotonic() < deadline, p.communicate()
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err
    statuses = [json.loads((d / f"b{b}" / "metrics.json").read_text())["status"] for b in range(4)]
    assert any(s.startswith("interrupted") for s in statuses), statuses
    assert ck.finished_status(d) is None
    return d


def test_a_split_run_resumes_to_the_uninterrupted_run(compose_cfg, interrupted, one_process,
                                                     tmp_path: Path, capsys) -> None:
    """resume=true resumes each worker from workers/<i>/: the robots' files are those of the
    run that was never stopped; then the run is complete and a second resume does nothing."""
    d = tmp_path / "run"
    shutil.copytree(interrupted, d)
    stopped = stopped_workers(d)
    cfg = compose_cfg(*RUN, "robot.engine=pybullet", "resume=true", hydra=False)
    run(cfg, d)
    for i in stopped:  # resumed from its checkpoint, not run again
        assert "gso-run: resuming" in (d / W.WORKERS_DIR / str(i) / W.WORKER_LOG).read_text()
    assert_same_robots(one_process["pybullet"], d, 4)
    assert ck.finished_status(d) == "completed"
    capsys.readouterr()
    run(cfg, d)
    assert "already completed" in capsys.readouterr().out


def test_a_resume_with_another_split_names_workers(compose_cfg, interrupted, tmp_path: Path) -> None:
    d = tmp_path / "run"
    shutil.copytree(interrupted, d)
    for workers in (1, 3):
        with pytest.raises(ConfigError, match=rf"workers={workers}.*2 worker process"):
            run(compose_cfg(*RUN, "robot.engine=pybullet", "resume=true", f"workers={workers}",
                            hydra=False), d)


def test_a_failed_worker_is_named_and_the_others_finish(compose_cfg, interrupted,
                                                        tmp_path: Path) -> None:
    """A stopped worker's checkpoints are damaged: it fails on resume, the other worker
    completes its robots, and the error names the damaged worker, its exit code, why and its
    log.  The SIGINT may land after one worker has finished its 3 s (a busy machine): the
    damaged one is a worker that was stopped."""
    d = tmp_path / "run"
    shutil.copytree(interrupted, d)
    lanes = ((0, 1), (2, 3))
    bad = stopped_workers(d, lanes)[-1]
    good = 1 - bad
    for p in ck.checkpoint_files(d / W.WORKERS_DIR / str(bad)):
        p.write_bytes(b"damaged")
    with pytest.raises(W.WorkerFailed) as e:
        run(compose_cfg(*RUN, "robot.engine=pybullet", "resume=true", hydra=False), d)
    msg = str(e.value)
    lo, hi = lanes[bad]
    assert msg.startswith(f"gso-run: worker {bad} (lanes {lo}-{hi}) failed with exit code 1")
    assert "cannot resume" in msg and str(d / W.WORKERS_DIR / str(bad) / W.WORKER_LOG) in msg
    assert f"worker {good}" not in msg
    for b in lanes[good]:
        assert json.loads((d / f"b{b}" / "metrics.json").read_text())["status"] == "completed"


@pytest.mark.parametrize("value", ["0", "-2", "abc", "1.5"])
def test_a_bad_workers_value_is_one_line_before_anything_is_written(tmp_path: Path, value: str) -> None:
    out = tmp_path / "outputs" / "bad"
    p = gso_run(f"workers={value}", "duration=0.5", f"hydra.run.dir={out}", cwd=tmp_path)
    stdout, stderr = p.communicate(timeout=300)
    assert p.returncode != 0
    assert f"workers={value}" in stderr and "allowed" in stderr
    assert "Traceback" not in stderr + stdout
    assert not (tmp_path / "outputs").exists()


def test_lane_ranges_are_contiguous_and_nearly_equal() -> None:
    assert W.lane_ranges(16, 2) == [(0, 8), (8, 16)]
    assert W.lane_ranges(5, 3) == [(0, 2), (2, 4), (4, 5)]
    assert W.lane_ranges(3, 3) == [(0, 1), (1, 2), (2, 3)]


def test_how_many_workers(compose_cfg, tmp_path: Path, monkeypatch) -> None:
    """null: one per core (at most batch_size) for a single run, 1 in a sweep job; a number is
    clipped to batch_size; B = 1 is never split."""
    monkeypatch.setattr(W, "machine_cores", lambda: 4)

    def plan(*overrides: str, sweep_job: bool = False) -> tuple[int, str | None]:
        return W.plan(compose_cfg(*overrides, hydra=False), tmp_path, sweep_job, has_callbacks=False)

    assert plan("batch_size=16") == (4, None)
    assert plan("batch_size=3") == (3, None)
    assert plan("batch_size=16", sweep_job=True) == (1, None)
    assert plan("batch_size=16", "workers=8", sweep_job=True) == (8, None)
    assert plan("batch_size=3", "workers=8") == (3, None)
    assert plan("batch_size=16", "workers=1") == (1, None)
    assert plan("batch_size=1", "workers=4") == (1, None)


@pytest.mark.parametrize("override, why", [
    ("live.enabled=true", "live page"),
    ("replay=some/run", "replay"),
    ("controller.device=cuda", "controller.device=cuda"),
    ("robot=fake_ring", "lane_offset"),
])
def test_the_batch_stays_in_one_process_where_it_must(compose_cfg, tmp_path: Path, override: str,
                                                      why: str) -> None:
    cfg = compose_cfg("batch_size=4", "workers=2", override, hydra=False)
    n, line = W.plan(cfg, tmp_path, sweep_job=False, has_callbacks=False)
    assert n == 1 and line is not None and why in line
    assert line.startswith("gso-run: 4 robots in one process (workers=1)")
    n, line = W.plan(compose_cfg("batch_size=4", "workers=2", hydra=False), tmp_path,
                     sweep_job=False, has_callbacks=True)
    assert n == 1 and line is not None and "callbacks" in line


def test_a_split_run_is_finished_only_when_every_robot_is(tmp_path: Path) -> None:
    """finished_status: one worker's robots completed and another's interrupted is not finished
    (gso-reproduce keeps only completed runs)."""
    for b, status in enumerate(["completed", "completed", "interrupted at t=1.00s (SIGINT)", "completed"]):
        (tmp_path / f"b{b}").mkdir()
        (tmp_path / f"b{b}" / "metrics.json").write_text(json.dumps({"status": status}))
    assert ck.finished_status(tmp_path) is None
    # a robot's own directory is that robot: worker 0 (lanes 0-1) is done, resume skips it
    assert ck.finished_status(tmp_path / "b0") == "completed"
    assert W._done(tmp_path, W._Worker(0, 0, 2)) and not W._done(tmp_path, W._Worker(1, 2, 4))
    (tmp_path / "b2" / "metrics.json").write_text(json.dumps({"status": "completed"}))
    assert ck.finished_status(tmp_path) == "completed"
