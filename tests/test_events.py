"""The run's control events (sims/runner/events.py): submitted through RunControls, applied at a
control-step boundary, recorded in events.jsonl and TensorBoard, reapplied by resume and replay=.

The runs are FakeRobot rings (tests/conftest.py) of 3 simulated seconds: a few seconds each.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from conftest import CONF
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import sims.runner.cli as R
from sims.runner.callbacks import RunCallback, RunView
from sims.runner.checkpoint import CHECKPOINT
from sims.runner.config import ConfigError
from sims.runner.events import (
    EVENTS_FILE,
    KEYS,
    ReplayError,
    RunControls,
    check_event,
    read_events,
)

REPO = Path(__file__).resolve().parent.parent
BASE = ("robot=fake_ring", "teacher=cross_motor", "teacher.k=1", "duration=3", "seed=3",
        "figure_every=0", "progress=false", "checkpoint_every=1")


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


class Steer(RunCallback):
    """Submits ``plan[step]`` (a list of (key, value)) when ``step`` steps are done: applied at
    the boundary before control step ``step``."""

    def __init__(self, plan: dict[int, list[tuple[str, object]]]) -> None:
        self.plan = plan

    def on_start(self, run: RunView) -> None:
        self.on_step(run)

    def on_step(self, run: RunView) -> None:
        for key, value in self.plan.get(run.step, []):
            run.controls.submit(key, value)


class SignalAt(RunCallback):
    """Sends the process ``sig`` after control step ``step`` (the fault of an interrupted run)."""

    def __init__(self, step: int, sig: int = signal.SIGTERM) -> None:
        self.step, self.sig = step, sig

    def on_step(self, run: RunView) -> None:
        if run.step == self.step:
            os.kill(os.getpid(), self.sig)


def events(run_dir: Path) -> list[tuple[int, str, object]]:
    return [(e["step"], e["key"], e["value"]) for e in read_events(run_dir / EVENTS_FILE)]


def scalars(tb: Path) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(tb), size_guidance={"scalars": 0})
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def series(run_dir: Path) -> dict[str, np.ndarray]:
    with np.load(run_dir / "timeseries.npz") as z:
        return {k: z[k] for k in z.files}


def same_series(a: Path, b: Path) -> None:
    sa, sb = series(a), series(b)
    assert sorted(sa) == sorted(sb)
    for k in sa:
        assert sa[k].tobytes() == sb[k].tobytes(), k


#: A run steered by hand: γ up, k switched, the teacher off and on, k set, plus events that
#: change no trajectory (speed, a checkpoint).
PLAN = {
    0: [("run.speed", "fast")],
    60: [("guidance.gamma", 0.01)],
    130: [("teacher.switch", None)],
    170: [("teacher.enabled", False), ("checkpoint.now", None)],
    200: [("teacher.enabled", True)],
    240: [("teacher.k", -1), ("guidance.gamma", 0.02)],
}


def test_a_gamma_change_lands_in_events_jsonl_and_the_log_from_its_step(tmp_path) -> None:
    R.run(cfg(*BASE), tmp_path / "plain")
    R.run(cfg(*BASE), tmp_path / "run", callbacks=[Steer({120: [("guidance.gamma", 0.01)]})])
    lines = (tmp_path / "run" / EVENTS_FILE).read_text().splitlines()
    assert len(lines) == 1
    e = json.loads(lines[0])
    assert (e["step"], e["key"], e["value"]) == (120, "guidance.gamma", 0.01) and e["wall"] >= 0
    gamma = dict(scalars(tmp_path / "run" / "tb")["guidance/gamma"])
    assert all(g == 0 for s, g in gamma.items() if s <= 120)  # dumps of steps before 120
    assert all(g == pytest.approx(0.01) for s, g in gamma.items() if s > 120)
    assert scalars(tmp_path / "run" / "tb")["events/guidance.gamma"] == [(120, pytest.approx(0.01))]
    a, b = series(tmp_path / "plain"), series(tmp_path / "run")
    assert a["v"][:121].tobytes() == b["v"][:121].tobytes()  # step 120's learning uses γ first
    assert not np.array_equal(a["v"][121:], b["v"][121:])  # the agent's γ changed


def test_replay_reruns_a_steered_run_bit_for_bit(tmp_path) -> None:
    R.run(cfg(*BASE), tmp_path / "plain")
    R.run(cfg(*BASE), tmp_path / "steered", callbacks=[Steer(PLAN)])
    R.run(cfg(*BASE, f"replay={tmp_path / 'steered'}"), tmp_path / "replay")
    same_series(tmp_path / "steered", tmp_path / "replay")
    state = [e for e in events(tmp_path / "steered") if e[1] not in ("run.speed", "checkpoint.now")]
    assert events(tmp_path / "replay") == state  # the state events, at the same steps
    assert len(state) == 6
    k = series(tmp_path / "steered")["k"]
    assert set(k[:130]) == {1} and set(k[130:240]) == {0} and set(k[240:]) == {-1}
    assert not np.array_equal(series(tmp_path / "plain")["v"], series(tmp_path / "steered")["v"])


def test_a_batch_gets_one_robots_gamma(tmp_path) -> None:
    plan = {50: [("guidance.gamma", {"robot": 1, "value": 0.01})]}
    R.run(cfg(*BASE, "batch_size=2"), tmp_path / "run", callbacks=[Steer(plan)])
    assert events(tmp_path / "run") == [(50, "guidance.gamma", {"robot": 1, "value": 0.01})]
    g0 = [g for _, g in scalars(tmp_path / "run" / "b0" / "tb")["guidance/gamma"]]
    g1 = dict(scalars(tmp_path / "run" / "b1" / "tb")["guidance/gamma"])
    assert set(g0) == {0.0} and g1[60] == pytest.approx(0.01) and g1[50] == 0.0
    R.run(cfg(*BASE, "batch_size=2", f"replay={tmp_path / 'run'}"), tmp_path / "replay")
    for b in (0, 1):
        same_series(tmp_path / "run" / f"b{b}", tmp_path / "replay" / f"b{b}")


@pytest.mark.parametrize("from_prev", [False, True], ids=["at-interrupt", "earlier-checkpoint"])
def test_resume_with_events_equals_the_uninterrupted_run(tmp_path, from_prev) -> None:
    """Killed at step 150 (SIGTERM: a checkpoint there; the one of checkpoint.now at step 125,
    between two dumps, kept as previous); resumed from either: the events before it re-derived,
    those after it applied again, TensorBoard's events/ and guidance/gamma as in one run."""
    plan = {k: v for k, v in PLAN.items() if k < 150}
    plan[125] = [("checkpoint.now", None)]
    R.run(cfg(*BASE), tmp_path / "ref", callbacks=[Steer(plan)])
    run = tmp_path / "run"
    R.run(cfg(*BASE), run, callbacks=[Steer(plan), SignalAt(150)])
    assert json.loads((run / "metrics.json").read_text())["status"].startswith("interrupted at t=1.50s")
    if from_prev:  # as if the process died before its last checkpoint: resume from step 125
        (run / CHECKPOINT).unlink()
    R.run(cfg(*BASE, "resume=true"), run)  # no browser, no callbacks: the events file alone
    assert json.loads((run / "metrics.json").read_text())["status"] == "completed"
    same_series(tmp_path / "ref", run)
    assert events(run) == events(tmp_path / "ref")
    sa, sb = scalars(tmp_path / "ref" / "tb"), scalars(run / "tb")
    assert "events/checkpoint.now" in sa and "events/teacher.switch" in sa
    for tag in sa:
        if tag.startswith(("events/", "guidance/")):
            assert sa[tag] == sb[tag], tag


def test_pause_step_and_realtime_change_no_trajectory(tmp_path) -> None:
    """The loop waits while paused and advances exactly n steps on run.step; then at realtime
    speed simulated time follows the wall clock. The series equal an unsteered run's."""
    import threading

    seen: list[int] = []

    class Watch(RunCallback):
        def on_step(self, run: RunView) -> None:
            if run.step == 100:
                run.controls.submit("run.pause", True)
                threading.Thread(target=unpause, args=(run,), daemon=True).start()
            seen.append(run.step)

    def unpause(run: RunView) -> None:
        import time

        while not run.paused:
            time.sleep(0.01)
        time.sleep(0.1)
        assert run.step == 100 and seen[-1] == 100  # waiting at the boundary
        run.controls.submit("run.step", 3)
        while run.step < 103:
            time.sleep(0.01)
        time.sleep(0.1)
        assert run.step == 103 and run.paused
        run.controls.submit("run.speed", "realtime")
        run.controls.submit("run.pause", False)

    R.run(cfg(*BASE, "duration=1.5"), tmp_path / "plain")
    R.run(cfg(*BASE, "duration=1.5"), tmp_path / "run", callbacks=[Watch()])
    assert seen == list(range(1, 151))
    same_series(tmp_path / "plain", tmp_path / "run")
    ev = read_events(tmp_path / "run" / EVENTS_FILE)
    assert [(e["step"], e["key"]) for e in ev] == [
        (100, "run.pause"), (100, "run.step"), (103, "run.speed"), (103, "run.pause")]
    assert ev[-1]["wall"] - ev[-2]["wall"] < 0.5
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["wall_seconds"] - ev[-1]["wall"] >= 0.46  # the last 47 steps at realtime: 0.47 s


def test_checkpoint_now_writes_a_checkpoint_at_that_step(tmp_path) -> None:
    import torch

    steps: list[int] = []

    class Read(RunCallback):
        def on_step(self, run: RunView) -> None:
            if run.step == 40:
                steps.append(int(torch.load(run.checkpoint_dir / CHECKPOINT, weights_only=False)["step"]))

    R.run(cfg(*BASE, "checkpoint_every=0"), tmp_path,
          callbacks=[Steer({37: [("checkpoint.now", None)]}), Read()])
    assert steps == [37]


# ------------------------------------------------------------------ bad input: one line


@pytest.mark.parametrize(("key", "value", "named"), [
    ("guidance.gamma", -0.1, "guidance.gamma must be a number >= 0"),
    ("guidance.gamma", "high", "guidance.gamma must be"),
    ("guidance.gamma", {"robot": 2, "value": 0.1}, "with b in [0, 2)"),
    ("guidance.gamma", {"robot": 0}, "guidance.gamma must be"),
    ("teacher.k", 2, "teacher.k must be one of -1, 0, 1"),
    ("teacher.k", True, "teacher.k must be"),
    ("teacher.enabled", 1, "teacher.enabled must be true or false"),
    ("run.pause", "yes", "run.pause must be true or false"),
    ("run.step", 0, "run.step must be an integer n >= 1"),
    ("run.speed", "slow", 'run.speed must be "fast" or "realtime"'),
    ("checkpoint.now", 1, "checkpoint.now must be null"),
    ("clip.now", 0, "clip.now must be a number of seconds > 0"),
    ("guidance.gama", 0.1, "the event key must be one of guidance.gamma"),
])
def test_a_bad_event_is_one_line_naming_the_key(key, value, named) -> None:
    controls = RunControls(2)
    with pytest.raises(ValueError) as e:
        controls.submit(key, value)
    assert named in str(e.value) and "\n" not in str(e.value)
    assert not controls.pending() and controls.take() == []  # nothing queued


def test_teacher_keys_need_a_teacher_with_k() -> None:
    with pytest.raises(ValueError, match="^teacher.k: this run's teacher has no shift k"):
        check_event("teacher.k", 1, has_k=False)
    with pytest.raises(ValueError, match="^teacher.enabled: this run has no teacher"):
        check_event("teacher.enabled", True, has_teacher=False, has_k=False)
    assert set(KEYS) == {"guidance.gamma", "teacher.k", "teacher.switch", "teacher.enabled",
                         "run.pause", "run.step", "run.speed", "checkpoint.now", "clip.now"}


def test_replay_refuses_a_missing_dir_no_events_or_another_config(tmp_path) -> None:
    with pytest.raises(ReplayError, match="no such directory"):
        R.run(cfg(*BASE, f"replay={tmp_path / 'nope'}"), tmp_path / "a")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReplayError, match="holds no events.jsonl"):
        R.run(cfg(*BASE, f"replay={tmp_path / 'empty'}"), tmp_path / "b")
    R.run(cfg(*BASE, "duration=0.5"), tmp_path / "src")
    with pytest.raises(ReplayError, match=r"another config \(seed: 3 -> 4\)") as e:
        R.run(cfg(*BASE, "seed=4", f"replay={tmp_path / 'src'}"), tmp_path / "c")
    assert "\n" not in str(e.value)
    R.run(cfg(*BASE, "duration=1", f"replay={tmp_path / 'src'}"), tmp_path / "d")  # duration may differ
    with pytest.raises(ConfigError, match="replay.*resume=true"):
        R.run(cfg(*BASE, "resume=true", f"replay={tmp_path / 'src'}"), tmp_path / "e")


def test_a_live_run_resumes_without_the_page(tmp_path) -> None:
    """live.* is how the run is watched: a resume may leave it off (the events are in the file)."""
    from sims.runner.checkpoint import config_differences

    assert config_differences({"live": {"enabled": True}, "seed": 1}, {"live": {"enabled": False}, "seed": 1}) == []


# ------------------------------------------------------------------ live=true, live=false


def test_live_false_imports_nothing_of_sims_live(tmp_path) -> None:
    code = (
        "import sys; sys.path.insert(0, 'tests')\n"
        "import conftest\n"
        "from hydra import compose, initialize_config_dir\n"
        "import sims.runner.cli as R\n"
        f"with initialize_config_dir(config_dir={str(CONF)!r}, version_base='1.3'):\n"
        f"    c = compose(config_name='config', overrides={list(BASE) + ['duration=0.2']!r})\n"
        f"R.run(c, {str(tmp_path / 'run')!r})\n"
        "print('LIVE', sorted(m for m in sys.modules if m == 'sims.live' or m.startswith('sims.live.')))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "LIVE []" in r.stdout


def test_live_true_appends_the_pages_callback(tmp_path, monkeypatch) -> None:
    """With live.enabled the CLI imports sims.live by name and hangs its callback on the loop,
    with the run's controls (a stand-in module here: the page itself is tests/test_live*)."""
    made: list[tuple] = []

    class Page(RunCallback):
        def on_step(self, run: RunView) -> None:
            if run.step == 20:
                run.controls.submit("guidance.gamma", 0.005)

    def make_live_callback(live_cfg, controls, run_dirs):
        made.append((live_cfg.port, controls, list(run_dirs)))
        return Page()

    monkeypatch.setitem(sys.modules, "sims.live", types.SimpleNamespace(make_live_callback=make_live_callback))
    R.run(cfg(*BASE, "duration=0.5", "live.enabled=true", "live.port=8123"), tmp_path)
    assert made and made[0][0] == 8123 and isinstance(made[0][1], RunControls)
    assert made[0][2] == [tmp_path]
    assert events(tmp_path) == [(20, "guidance.gamma", 0.005)]


def test_live_true_is_short_for_live_enabled() -> None:
    from sims.runner.preflight import check_command_line, expand_shorthands

    assert expand_shorthands(["live=true", "seed=1", "live.port=9000"]) == \
        ["live.enabled=true", "seed=1", "live.port=9000"]
    check_command_line(expand_shorthands(["live=true"]), CONF)
    with pytest.raises(ConfigError, match="live.port"):
        check_command_line(["live.port=0"], CONF)


# ------------------------------------------------------------------ the library's live API


def test_cross_motor_teacher_set_k_and_switch_keep_k_at_consistent() -> None:
    from gso_torch._checks import ArgumentError
    from gso_torch.teachers import CrossMotorTeacher, PairwiseTeacher

    t = CrossMotorTeacher(6, k=1)
    t.set_k(-1, 100)
    assert [t.k_at(s) for s in (0, 99, 100, 500)] == [1, 1, -1, -1]  # the old k before 100
    assert t.switch(200) == 0 and t.k_at(199) == -1 and t.k_at(200) == 0  # k_sequence (0, 1)
    assert t.sources(250)[0] == [3]  # pi(0) = (0 + k + m // 2) mod m with k = 0
    with pytest.raises(ArgumentError, match="^k must be one of"):
        t.set_k(2, 300)
    with pytest.raises(ArgumentError, match="^t must be"):
        t.set_k(1, 150)  # before the last change
    s = CrossMotorTeacher(6, switch_every=50, k_sequence=(0, 1))
    s.set_k(1, 120)  # switching goes on from 120, from k = 1's place
    assert [s.k_at(x) for x in (119, 120, 169, 170, 220)] == [0, 1, 1, 0, 1]
    with pytest.raises(ArgumentError, match="explicit perm"):
        PairwiseTeacher().set_k(1, 0)


def test_guided_agent_sets_gamma_per_robot_and_the_teacher_off() -> None:
    import torch

    from gso_torch import GuidedAgent, SeMoX, Sox
    from gso_torch._checks import ArgumentError
    from gso_torch.teachers import CrossMotorTeacher

    g = GuidedAgent(SeMoX(4, 4, batch_size=3), CrossMotorTeacher(4))
    g.set_gamma(0.01)
    assert g.agent.gamma_teach.tolist() == [0.01] * 3
    g.set_gamma(0.5, robot=2)
    assert g.agent.gamma_teach.tolist() == [0.01, 0.01, 0.5]
    assert g.guidance_factor() is g.agent.gamma_teach  # in place: the kernels' views stay valid
    with pytest.raises(ArgumentError, match="^gamma must be a finite number >= 0"):
        g.set_gamma(-1.0)
    with pytest.raises(ArgumentError, match="^robot must be"):
        g.set_gamma(0.1, robot=3)
    sox = GuidedAgent(Sox(4, 4, batch_size=1, teaching=False), CrossMotorTeacher(4))
    sox.set_gamma(0.01)
    assert sox.agent.teaching and float(sox.agent.gamma[0]) == 0.01
    g.set_teacher_enabled(False)
    x = torch.zeros(3, 4, dtype=torch.float64)
    for _ in range(3):
        g.step(x)
    assert not g.agent.teach_pending.any()  # no targets while off
    g.set_teacher_enabled(True)
    g.step(x)
    assert g.agent.teach_pending.all()
    with pytest.raises(ArgumentError, match="^enabled must be true or false"):
        g.set_teacher_enabled(1)  # type: ignore[arg-type]
