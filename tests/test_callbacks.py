"""Run callbacks (sims/runner/callbacks.py): the loop calls them at fixed points with a RunView.

FakeRobot rings (tests/conftest.py) of a second or two; the clip callback on a real ARMBAND.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import CONF
from hydra import compose, initialize_config_dir

import sims.runner.cli as R
from sims.runner.callbacks import CallbackList, RunCallback, RunView

BASE = ("robot=fake_ring", "teacher=cross_motor", "teacher.switch_every=40", "duration=1.2",
        "seed=2", "figure_every=0", "progress=false", "guidance.gamma=0.01")


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


class Spy(RunCallback):
    """Records what every hook saw."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, int]] = []
        self.v: list[np.ndarray] = []
        self.k: list[int | None] = []
        self.y: dict[int, np.ndarray] = {}
        self.diag: list[set[str]] = []
        self.end_files: list[list[str]] = []

    def on_start(self, run: RunView) -> None:
        self.calls.append(("start", run.step))
        assert run.state is None and run.x.shape == (run.batch_size, run.robot.n_sensors)
        assert run.dt == 0.01 and run.t == 0.0 and not run.paused and run.speed == "fast"

    def on_step(self, run: RunView) -> None:
        self.calls.append(("step", run.step))
        assert run.t == pytest.approx(run.step * run.dt)
        self.v.append(run.v.copy())
        assert np.array_equal(run.series.v[run.step - 1], run.v)  # the series row of this step
        self.k.append(run.k)
        if (run.step - 1) % run.series.every in (0, 9):  # 9: the steps of a dump, too
            self.y[run.step - 1] = run.y.copy()
        assert run.gammas.tolist() == [0.01] * run.batch_size and run.teacher_enabled

    def on_dump(self, run: RunView, diag: dict[str, np.ndarray]) -> None:
        self.calls.append(("dump", run.step))
        self.diag.append(set(diag))

    def on_end(self, run: RunView) -> None:
        self.calls.append(("end", run.step))
        self.end_files.append(sorted(p.name for p in run.run_dirs[0].iterdir()))


def test_a_callback_sees_every_step_in_order(tmp_path: Path) -> None:
    spy = Spy()
    R.run(cfg(*BASE, "batch_size=2"), tmp_path, callbacks=[spy])
    T = 120
    steps = [s for name, s in spy.calls if name == "step"]
    assert steps == list(range(1, T + 1))
    assert spy.calls[0] == ("start", 0) and spy.calls[-1] == ("end", T)
    dumps = [s for name, s in spy.calls if name == "dump"]
    assert dumps == list(range(10, T + 1, 10))
    for s in dumps:  # on_dump comes after the step's control step and before its on_step
        i = spy.calls.index(("dump", s))
        assert spy.calls[i - 1] == ("step", s - 1) and spy.calls[i + 1] == ("step", s)
    assert all({"tle", "prediction_error"} <= d for d in spy.diag)
    assert len(spy.end_files) == 1  # on_end once, after the outputs
    assert {"metrics.json", "timeseries.npz"} <= set(spy.end_files[0])
    for b in range(2):
        ts = np.load(tmp_path / f"b{b}" / "timeseries.npz")
        assert np.array_equal(np.array(spy.v)[:, b], ts["v"])
        assert spy.k[:-1] == ts["k"][1:].tolist()  # the k of the next step, as logged then
        for t, y in spy.y.items():  # the motor values the step sent, as decimated
            if t % 10 == 0:
                assert np.array_equal(y[b].astype(np.float32), ts["y"][t // 10])
        for t, y in spy.y.items():  # FakeRobot: v = mean(y) of the step
            assert np.mean(y[b]) == pytest.approx(ts["v"][t], abs=1e-12)


def test_the_run_is_the_same_with_and_without_callbacks(tmp_path: Path) -> None:
    R.run(cfg(*BASE), tmp_path / "a")
    R.run(cfg(*BASE), tmp_path / "b", callbacks=[Spy(), RunCallback()])
    for name in ("v", "x", "y", "k"):
        a, b = (np.load(tmp_path / d / "timeseries.npz")[name] for d in "ab")
        assert a.tobytes() == b.tobytes(), name


def test_an_injected_fault_stops_the_run_with_the_data_kept(tmp_path: Path) -> None:
    """Fault injection as a callback: an error raised after step 50 ends the run like the
    robot's own error; what was simulated is written."""

    class Fault(RunCallback):
        def on_step(self, run: RunView) -> None:
            if run.step == 50:
                raise RuntimeError("injected")

    R.run(cfg(*BASE), tmp_path, callbacks=[Fault()])
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "error at t=0.50s: injected" and m["steps"] == 50
    assert np.load(tmp_path / "timeseries.npz")["v"].size == 50


def test_callback_list_takes_only_callbacks() -> None:
    with pytest.raises(TypeError, match="RunCallback instances, got function"):
        CallbackList([lambda run: None])  # type: ignore[list-item]
    plain = CallbackList([RunCallback()])
    assert plain._step == []  # a callback without on_step costs nothing per step


def test_clip_now_writes_a_gif_of_the_last_seconds(tmp_path: Path) -> None:
    from PIL import Image

    from sims.clips import ClipCallback

    class Ask(RunCallback):
        def on_step(self, run: RunView) -> None:
            if run.step == 60:
                run.controls.submit("clip.now", 0.3)

    c = cfg("robot=armband", "robot.segments=6", "duration=0.8", "progress=false", "figure_every=0")
    robot, _, _ = R.build(c)
    clip = ClipCallback(robot, every_s=0.05, width=64, height=48)
    robot.close()
    R.run(c, tmp_path, callbacks=[Ask(), clip])
    assert [p.name for p in clip.written] == ["clip_t0.7s.gif"]  # seen at the next frame, 70
    with Image.open(clip.written[0]) as im:
        assert im.n_frames == 6 and im.size == (64, 48)  # 0.3 s at 20 frames per second
