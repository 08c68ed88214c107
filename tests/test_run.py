"""End to end: gso-run writes config, event files, series, checkpoint and consistent metrics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sims import metrics as M
from sims.runner.cli import remove_fresh_run_dir, run

REPO = Path(__file__).resolve().parent.parent
KEYS = {"mean_v", "mean_abs_v", "rho_vk", "dist", "tts", "area_coverage", "mean_abs_omega_z",
        "sim_seconds", "wall_seconds", "status"}


def gso_run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, HYDRA_FULL_ERROR="")
    env.pop("HYDRA_FULL_ERROR")
    # A generous timeout: under pytest -n another worker shares the cores.
    return subprocess.run([sys.executable, "-m", "sims.runner", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def scalars(tb: Path) -> dict[str, np.ndarray]:
    acc = EventAccumulator(str(tb), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    return {tag: np.array([e.value for e in acc.Scalars(tag)]) for tag in acc.Tags()["scalars"]}


def check_metrics_match_series(d: Path) -> dict:
    m = json.loads((d / "metrics.json").read_text())
    assert KEYS <= set(m)
    ts = np.load(d / "timeseries.npz")
    v = ts["v"]
    assert v.size == m["steps"] and m["sim_seconds"] == pytest.approx(v.size * float(ts["dt"]))
    assert m["mean_v"] == pytest.approx(v.mean())
    assert m["mean_abs_v"] == pytest.approx(np.abs(v).mean())
    assert m["mean_abs_omega_z"] == pytest.approx(np.abs(ts["omega_z"]).mean())
    return m


def test_speed_cap_share_counts_the_capped_control_steps(tmp_path: Path) -> None:
    # A cap far below the ring's settling speeds acts at nearly every control step; the tag is the
    # share per dump, so it lies in [0, 1] (the default cap's stays 0: test_armband_end_to_end).
    out = tmp_path / "run"
    r = gso_run("robot=armband", "robot.speed_cap=0.001", "duration=1", "log_every=10",
                f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    share = scalars(out / "tb")["motion/speed_cap_share"]
    assert share.size == 10 and ((share >= 0) & (share <= 1)).all(), share
    assert share.mean() > 0.5, share


def test_armband_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "run"
    r = gso_run("robot=armband", "robot.segments=13", "controller=semox", "teacher=cross_motor",
                "teacher.k=1", "guidance.gamma=0.003", "duration=3", "seed=7",
                "log_every=10", "figure_every=2", f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    for f in (".hydra/config.yaml", ".hydra/overrides.yaml", "config.yaml", "checkpoint.pt",
              "timeseries.npz", "metrics.json"):
        assert (out / f).exists(), f
    m = check_metrics_match_series(out)
    assert m["status"] == "completed" and m["sim_seconds"] == pytest.approx(3.0)
    ts = np.load(out / "timeseries.npz")
    assert m["dist"] == pytest.approx(M.distance(ts["v"], 0.01, 0.4))
    assert m["rho_vk"] is None  # fixed k: D constant
    assert m["area_coverage"] is None
    assert set(ts["k"]) == {1}
    tags = scalars(out / "tb")
    v_tag = "behaviour/1_velocity_armband"  # numbered and named by the robot kind (recorder.tag)
    for tag in (v_tag, "motion/v_trailing_10s_armband", "motion/v_trailing_1min_armband", "guidance/gamma",
                "guidance/k", "motion/abs_omega_z", "motion/speed_cap_share", "motion/closure_gap",
                "learning/tle", "learning/prediction_error", "learning/norm_C", "learning/norm_A"):
        assert tag in tags, tag
    assert tags[v_tag].size == 30  # 300 steps / log_every 10
    assert not tags["motion/speed_cap_share"].any()  # 3 s from rest: the cap never acts
    assert (tags["motion/closure_gap"] >= 0).all() and tags["motion/closure_gap"].max() < 0.01
    # logged velocity = means of the saved series over each 10-step block
    np.testing.assert_allclose(tags[v_tag], ts["v"].reshape(30, 10).mean(1), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(tags["guidance/gamma"], 0.003, rtol=1e-6)
    cfg = (out / "config.yaml").read_text()
    assert "gamma_teach: 0.003" in cfg and "experiment_name" in cfg
    ck = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ck["step"] == 300 and "agent" in ck
    # the run's picture exists, is not blank, and the closing lines say where everything is
    import matplotlib.image as mpimg

    img = mpimg.imread(out / "run.png")
    assert img.shape[0] > 100 and img[..., :3].std() > 0.05
    assert f"Plot: {out / 'run.png'}" in r.stdout and "tensorboard --logdir" in r.stdout


def test_twowheeled_end_to_end(tmp_path: Path) -> None:
    out = tmp_path / "run"
    r = gso_run("robot=twowheeled", "controller=sox", "teacher=pairwise", "guidance.gamma=0.01",
                "duration=2", "seed=1", "figure_every=0", f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    m = check_metrics_match_series(out)
    assert m["tts"] is None and m["dist"] is None and m["rho_vk"] is None
    ts = np.load(out / "timeseries.npz")
    assert m["area_coverage"] == pytest.approx(
        M.area_coverage(ts["com_xy"], (-5, 5), (-5, 5), boxes=300)
    )
    assert 0 < m["area_coverage"] < 100
    tags = scalars(out / "tb")
    assert "behaviour/3_area_coverage" in tags and "behaviour/2_rho_vk" not in tags
    assert "behaviour/1_velocity_twowheeled" in tags
    assert tags["behaviour/3_area_coverage"][-1] == pytest.approx(m["area_coverage"], rel=1e-5)


def test_batched_run_matches_metrics_per_robot(compose_cfg, tmp_path: Path) -> None:
    cfg = compose_cfg("robot=fake_ring", "controller=semox", "teacher=cross_motor",
                      "teacher.switch_every=50", "batch_size=3", "guidance.gammas=[0,0.01,0.02]",
                      "duration=2", "seed=4", "figure_every=1", "progress=false", hydra=False)
    run(cfg, tmp_path)
    assert (tmp_path / "checkpoint.pt").exists()
    for b in range(3):
        d = tmp_path / f"b{b}"
        m = check_metrics_match_series(d)
        assert m["gamma"] == [0, 0.01, 0.02][b] and m["seed"] == 4 + b and m["batch_index"] == b
        ts = np.load(d / "timeseries.npz")
        assert m["rho_vk"] == pytest.approx(M.rho_vk(ts["v"], ts["k"]))
        assert m["tts"] == M.time_to_start(ts["v"], 0.01, direction=M.direction_signal(ts["k"]))
        tags = scalars(d / "tb")
        assert tags["behaviour/2_rho_vk"][-1] == pytest.approx(m["rho_vk"], abs=1e-6)
        assert "seed: " + str(4 + b) in (d / "config.yaml").read_text()


def test_each_robots_config_keeps_the_adaptive_guidance(compose_cfg, tmp_path: Path) -> None:
    """config.yaml is the whole run: with guidance.adapt the rule and its parameters stay in it."""
    cfg = compose_cfg("robot=fake_ring", "controller=semox", "teacher=cross_motor",
                      "batch_size=2", "guidance.gamma=0.002", "guidance.adapt=true",
                      "guidance.adaptive.rate_up=0.05", "duration=1", "progress=false", hydra=False)
    run(cfg, tmp_path)
    for b in range(2):
        saved = yaml.safe_load((tmp_path / f"b{b}" / "config.yaml").read_text())["guidance"]
        assert saved["adapt"] is True and saved["gamma"] == 0.002 and saved["gammas"] is None
        assert saved["adaptive"]["rate_up"] == 0.05


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("controller=nonexisting", "controller"),
        ("controller.nonexisting=1", "nonexisting"),
        ("guidance.gamma=-0.5", "guidance.gamma"),
        ("robot.segments=2", "robot.segments"),
        ("teacher.k=2", "teacher.k"),
        ("duration=0", "duration"),
        ("robot.engine=ode", "robot.engine"),
        ("+nosuchkey=1", "nosuchkey"),
        ("+guidance.gama=0.01", "guidance.gama"),
        ("seed=-1", "seed"),
        ("duration=1e12", "duration"),
    ],
)
def test_bad_input_exits_cleanly(tmp_path: Path, override: str, key: str) -> None:
    out = tmp_path / "outputs" / "bad"
    r = gso_run(override, f"hydra.run.dir={out}", cwd=tmp_path)
    assert r.returncode != 0
    assert key in r.stderr
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    assert not out.exists() and not (tmp_path / "outputs").exists()


def test_fake_robot_implements_the_protocol() -> None:
    from conftest import FakeRobot

    from sims.robots.protocol import RobotLike

    assert isinstance(FakeRobot(batch_size=2, wheeled=True), RobotLike)


def test_positions_are_stored_in_each_robots_frame(compose_cfg, tmp_path: Path) -> None:
    """The loop stores state().com as the robot gives it: each robot's own frame, never offset.

    FakeRobot's frames sit 10 m apart in the world; every robot of the batch starts at (0, 0) of
    its frame and gets the coverage it would get alone."""
    base = ("robot=fake_wheeled", "controller=sox", "teacher=pairwise", "guidance.gamma=0.01",
            "duration=2", "seed=3", "figure_every=0", "progress=false")
    run(compose_cfg(*base, "batch_size=3", hydra=False), tmp_path / "batch")
    for b in range(3):
        ts = np.load(tmp_path / "batch" / f"b{b}" / "timeseries.npz")
        assert abs(ts["com_xy"][0, 0]) < 0.05 and abs(ts["com_xy"][0, 1]) < 0.05
        m = json.loads((tmp_path / "batch" / f"b{b}" / "metrics.json").read_text())
        assert m["area_coverage"] > 0
    run(compose_cfg(*base, hydra=False), tmp_path / "alone")
    alone = json.loads((tmp_path / "alone" / "metrics.json").read_text())
    b0 = json.loads((tmp_path / "batch" / "b0" / "metrics.json").read_text())
    assert b0["area_coverage"] == alone["area_coverage"]


_ENGINE_BATCH_TOL = {"pybullet": 1e-9, "mujoco": 1e-6}
_BATCH_CASES = {
    "twowheeled": (("robot=twowheeled", "controller=sox", "teacher=pairwise", "guidance.gamma=0.01"),
                   ("area_coverage", "mean_v", "mean_abs_v", "mean_abs_omega_z")),
    "armband": (("robot=armband", "robot.segments=6", "controller=semox", "teacher=cross_motor",
                 "teacher.k=1", "guidance.gamma=0.003"),
                ("mean_v", "mean_abs_v", "dist")),
}


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
@pytest.mark.parametrize("kind", ["twowheeled", "armband"])
def test_batch_gives_each_robot_its_own_metrics(compose_cfg, tmp_path: Path, kind: str,
                                                engine: str) -> None:
    """B = 2 in each engine: both robots start at their own frame's origin, and robot 1 of the
    batch has the metrics of robot 1 run alone (same seed, same lane or arena), to 1e-9 in
    PyBullet and to MuJoCo's batching tolerance (measured ~1e-8 on the state)."""
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    overrides, keys = _BATCH_CASES[kind]
    base = (*overrides, f"robot.engine={engine}", "duration=1", "figure_every=0",
            "progress=false")
    run(compose_cfg(*base, "batch_size=2", "seed=1", hydra=False), tmp_path / "batch")
    run(compose_cfg(*base, "seed=2", "robot.lane_offset=1", hydra=False), tmp_path / "alone")
    got = json.loads((tmp_path / "batch" / "b1" / "metrics.json").read_text())
    want = json.loads((tmp_path / "alone" / "metrics.json").read_text())
    starts = [np.load(tmp_path / "batch" / f"b{b}" / "timeseries.npz")["com_xy"][0]
              for b in (0, 1)]
    np.testing.assert_allclose(starts[0], starts[1], atol=1e-6)
    assert np.abs(starts[0]).max() < 0.1
    if kind == "twowheeled":
        assert got["area_coverage"] > 0
    for key in keys:
        assert got[key] == pytest.approx(want[key], abs=_ENGINE_BATCH_TOL[engine]), key


def test_remove_fresh_run_dir_keeps_real_runs(tmp_path: Path) -> None:
    d = tmp_path / "run"
    (d / ".hydra").mkdir(parents=True)
    (d / ".hydra" / "config.yaml").write_text("a: 1")
    (d / "metrics.json").write_text("{}")
    assert not remove_fresh_run_dir(d) and d.exists()
    (d / "metrics.json").unlink()
    (d / "run.log").write_text("")
    assert remove_fresh_run_dir(d) and not d.exists()


@pytest.mark.parametrize("omp", [None, "2"])
def test_a_run_uses_one_torch_thread_unless_omp_num_threads_says(compose_cfg, tmp_path: Path, monkeypatch,
                                                                 omp: str | None) -> None:
    """Small tensors: torch's thread pool costs more than it gives (DEP 0.35 ms a step on one
    thread, 12 ms with the default); a user's OMP_NUM_THREADS is left alone."""
    if omp is None:
        monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    else:
        monkeypatch.setenv("OMP_NUM_THREADS", omp)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        run(compose_cfg("robot=fake_ring", "controller=semox", "duration=0.2", "progress=false",
                        hydra=False), tmp_path)
        assert torch.get_num_threads() == (1 if omp is None else 2)
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize(("extra", "warned"), [((), True), (("guidance.gamma=0.01",), False),
                                               (("teacher=none",), False)])
def test_a_teacher_without_guidance_factor_is_noted(compose_cfg, tmp_path: Path, caplog, extra, warned) -> None:
    cfg = compose_cfg("robot=fake_ring", "controller=semox", "teacher=cross_motor", *extra,
                      "duration=0.2", "progress=false", hydra=False)
    with caplog.at_level("WARNING", logger="sims.runner.cli"):
        run(cfg, tmp_path)
    assert any("its targets have no effect" in r.getMessage() for r in caplog.records) is warned
