"""Reliability of runs: checkpoint/resume, signals, numerical faults, config and disk.

Resume is rebuild-and-replay (docs/reliability.md), so an interrupted and resumed run must give
the uninterrupted run's metrics, time series and TensorBoard scalars bit for bit.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import CONF, FakeRobot
from hydra import compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import sims.runner.cli as R
from sims.runner.callbacks import RunCallback, RunView
from sims.runner.checkpoint import (
    CHECKPOINT,
    PREVIOUS,
    ResumeError,
    load_checkpoint,
    load_newest,
    write_checkpoint,
)
from sims.runner.config import ConfigError, validate

REPO = Path(__file__).resolve().parent.parent
TESTS = Path(__file__).resolve().parent
VOLATILE = {"wall_seconds", "realtime_factor"}


# ------------------------------------------------------------------ robots with faults


class KillRobot(FakeRobot):
    """A FakeRobot that sends itself a signal at step ``$GSO_TEST_KILL_STEP`` (and seed, if set).

    Its speed cap acts at every third step and its closure gap is largest at the first step of
    each 10-step dump window, so a resume that loses the open window's part before the
    checkpoint writes other ``motion/`` scalars than the uninterrupted run."""

    def reset(self, seed: int = 0) -> torch.Tensor:
        self._seed, self._n = seed, 0
        self.speed_cap_hits = np.zeros(self.batch_size, dtype=np.int64)
        return super().reset(seed)

    def state(self):
        st = super().state()
        st.closure_gap[:] = 1e-3 / ((self._n - 1) % 10 + 1) * (1 + np.arange(self.batch_size))
        return st

    def step(self, y):
        self._n += 1
        if self._n % 3 == 0:
            self.speed_cap_hits += 1
        at = os.environ.get("GSO_TEST_KILL_STEP")
        only = os.environ.get("GSO_TEST_KILL_SEED")
        if at and self._n == int(at) and (only is None or int(only) == self._seed):
            os.kill(os.getpid(), getattr(signal, os.environ.get("GSO_TEST_KILL_SIG", "SIGTERM")))
        return super().step(y)


class NanRobot(FakeRobot):
    """Sensor dropouts: channel 0 of robot 0 is NaN every 7th step from step 50 on."""

    def reset(self, seed: int = 0) -> torch.Tensor:
        self._n = 0
        return super().reset(seed)

    def step(self, y):
        x = super().step(y)
        self._n += 1
        if self._n >= 50 and self._n % 7 == 0:
            x[0, 0] = float("nan")
        return x


class ExplodingRobot(KillRobot):
    """Robot 1's ring opens (closure gap 1 m) from step 120 on (and it can be killed)."""

    def state(self):
        st = super().state()
        if self._n >= 120 and self.batch_size > 1:
            st.closure_gap[1] = 1.0
        return st


class AmplifyingRobot(FakeRobot):
    """Pushes the agent to diverge: from step 100 on, the sensors are multiplied by 1e5."""

    def reset(self, seed: int = 0) -> torch.Tensor:
        self._n = 0
        return super().reset(seed)

    def step(self, y):
        self._n += 1
        x = super().step(y)
        return x * 1e5 if self._n >= 100 else x


cs = ConfigStore.instance()
for name, cls in (("kill_ring", KillRobot), ("nan_ring", NanRobot), ("explode_ring", ExplodingRobot),
                  ("amplify_ring", AmplifyingRobot)):
    cs.store(group="robot", name=name, node={"_target_": f"test_reliability.{cls.__name__}", "segments": 4})


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


BASE = ("robot=kill_ring", "teacher.switch_every=50", "duration=3", "seed=4", "figure_every=1",
        "progress=false", "checkpoint_every=0.5")


# ------------------------------------------------------------------ helpers


def scalars(tb: Path) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(tb), size_guidance={"scalars": 0})
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]
            if not t.startswith("~final/")}


def assert_same_run(a: Path, b: Path) -> None:
    """metrics.json (but wall time), timeseries.npz and TensorBoard scalars equal bit for bit."""
    ma, mb = (json.loads((d / "metrics.json").read_text()) for d in (a, b))
    assert {k: v for k, v in ma.items() if k not in VOLATILE} == \
        {k: v for k, v in mb.items() if k not in VOLATILE}
    ta, tb = np.load(a / "timeseries.npz"), np.load(b / "timeseries.npz")
    assert sorted(ta.files) == sorted(tb.files)
    for k in ta.files:
        assert ta[k].tobytes() == tb[k].tobytes(), k
    sa, sb = scalars(a / "tb"), scalars(b / "tb")
    assert sa.keys() == sb.keys()
    for tag in sa:
        assert sa[tag] == sb[tag], tag  # same steps, same values, no duplicates


def kill_at(monkeypatch, step: int, sig: str = "SIGTERM") -> None:
    monkeypatch.setenv("GSO_TEST_KILL_STEP", str(step))
    monkeypatch.setenv("GSO_TEST_KILL_SIG", sig)


# ------------------------------------------------------------------ resume


_rng = random.Random(20261212)
STEPS = sorted({_rng.randrange(1, 300) for _ in range(2)} | {150})  # 150: on a checkpoint


@pytest.mark.parametrize("step", STEPS)
def test_interrupt_at_random_step_and_resume_is_bitwise(tmp_path, monkeypatch, step) -> None:
    ref, run = tmp_path / "ref", tmp_path / "run"
    R.run(cfg(*BASE, "batch_size=2"), ref)
    kill_at(monkeypatch, step)
    R.run(cfg(*BASE, "batch_size=2"), run)
    m = json.loads((run / "b0" / "metrics.json").read_text())
    assert m["status"] == f"interrupted at t={step * 0.01:.2f}s (SIGTERM)"
    assert m["steps"] == step  # what was simulated is written
    assert (run / "motors.f64").stat().st_size == step * 2 * 4 * 8
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored
    monkeypatch.delenv("GSO_TEST_KILL_STEP")
    R.run(cfg(*BASE, "batch_size=2", "resume=true"), run)
    for b in range(2):
        assert_same_run(ref / f"b{b}", run / f"b{b}")
    assert not (run / "motors.f64").exists()  # only needed to resume
    ck = torch.load(run / "checkpoint.pt", weights_only=False)
    assert ck["step"] == 300


def test_resume_completed_run_is_left_alone(tmp_path, capsys) -> None:
    R.run(cfg(*BASE), tmp_path)
    before = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")}
    R.run(cfg(*BASE, "resume=true"), tmp_path)
    assert "already completed" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*")} == before


def test_resume_checks_config_and_replay(tmp_path, monkeypatch) -> None:
    kill_at(monkeypatch, 120)
    R.run(cfg(*BASE), tmp_path)
    monkeypatch.delenv("GSO_TEST_KILL_STEP")
    with pytest.raises(ResumeError, match="another config.*seed"):
        R.run(cfg(*BASE, "seed=5", "resume=true"), tmp_path)
    ck = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    ck["x"] = ck["x"] + 1e-12  # a replay that does not reproduce the stored sensors
    write_checkpoint(tmp_path / "checkpoint.pt", ck)  # a valid checksum: only the replay can tell
    with pytest.raises(ResumeError, match="did not reproduce"):
        R.run(cfg(*BASE, "resume=true"), tmp_path)


def test_resume_without_checkpoint_starts_fresh(tmp_path) -> None:
    R.run(cfg(*BASE, "resume=true"), tmp_path / "new")
    assert json.loads((tmp_path / "new" / "metrics.json").read_text())["status"] == "completed"


class SignalAt(RunCallback):
    """Fault injection as a run callback: the process gets ``sig`` after control step ``step``."""

    def __init__(self, step: int, sig: int) -> None:
        self.step, self.sig = step, sig

    def on_step(self, run: RunView) -> None:
        if run.step == self.step:
            os.kill(os.getpid(), self.sig)


def test_armband_interrupted_and_resumed_is_bitwise(tmp_path) -> None:
    """The real physics: PyBullet rebuilt by reset(seed) and replayed gives the same run."""
    args = ("robot=armband", "robot.segments=6", "teacher.k=1", "guidance.gamma=0.003",
            "duration=1.5", "seed=3", "figure_every=0", "progress=false", "checkpoint_every=0.5")
    R.run(cfg(*args), tmp_path / "ref")
    R.run(cfg(*args), tmp_path / "run", callbacks=[SignalAt(83, signal.SIGINT)])
    st = json.loads((tmp_path / "run" / "metrics.json").read_text())["status"]
    assert st == "interrupted at t=0.83s (SIGINT)"
    R.run(cfg(*args, "resume=true"), tmp_path / "run")
    assert_same_run(tmp_path / "ref", tmp_path / "run")


# ------------------------------------------------------------------ damaged and foreign checkpoints


def damage(path: Path, where: str) -> None:
    """Overwrite 4 bytes of a checkpoint: in the zip's first header (``zip``: torch.load fails) or
    in the middle of each tensor's bytes (``tensor``: torch.load does not notice)."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        recs = [i for i in z.infolist() if "/data/" in i.filename and i.file_size >= 4]
    offsets = [0]
    if where == "tensor":
        offsets = []
        for rec in recs:
            h = rec.header_offset
            name_len, extra_len = (int.from_bytes(data[h + o:h + o + 2], "little") for o in (26, 28))
            offsets.append(h + 30 + name_len + extra_len + (rec.file_size - 4) // 2)
    for off in offsets:
        data[off:off + 4] = bytes(b ^ 0xFF for b in data[off:off + 4])
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("where", ["zip", "tensor"])
def test_damaged_newest_checkpoint_resumes_from_the_previous_bitwise(tmp_path, monkeypatch, capsys,
                                                                     where) -> None:
    ref, run = tmp_path / "ref", tmp_path / "run"
    R.run(cfg(*BASE, "batch_size=2"), ref)
    assert not (ref / PREVIOUS).exists()  # a completed run keeps no previous checkpoint
    kill_at(monkeypatch, 237)
    R.run(cfg(*BASE, "batch_size=2"), run)
    monkeypatch.delenv("GSO_TEST_KILL_STEP")
    assert load_checkpoint(run / CHECKPOINT)["step"] == 237  # written at the interruption
    assert load_checkpoint(run / PREVIOUS)["step"] == 200  # the last periodic one before it
    damage(run / CHECKPOINT, where)
    if where == "tensor":
        torch.load(run / CHECKPOINT, weights_only=False)  # torch alone would resume a wrong state
    capsys.readouterr()
    R.run(cfg(*BASE, "batch_size=2", "resume=true"), run)
    out = capsys.readouterr().out
    assert f"resuming {run} from t=2.00s of {PREVIOUS}, the newest readable: {run / CHECKPOINT} " \
        "is unreadable (" in out
    for b in range(2):
        assert_same_run(ref / f"b{b}", run / f"b{b}")  # series and TensorBoard cut back to step 200
    assert (run / (CHECKPOINT + ".unreadable")).is_file()  # kept to look at, out of the rotation


def test_rotation_keeps_a_readable_checkpoint_and_names_both_when_none_is(tmp_path) -> None:
    ck = tmp_path / CHECKPOINT
    for step in (1, 2):
        write_checkpoint(ck, {"step": step, "agent": {"C": torch.full((4, 4), float(step))},
                              "x": np.full((2, 3), step, dtype=np.float64)})
    assert load_checkpoint(ck)["step"] == 2 and load_checkpoint(tmp_path / PREVIOUS)["step"] == 1
    assert load_newest(tmp_path)["file"] == str(ck)
    os.replace(ck, tmp_path / "saved")  # a kill between the two renames: only the previous is left
    assert load_newest(tmp_path)["step"] == 1
    os.replace(tmp_path / "saved", ck)
    damage(ck, "tensor")
    damage(tmp_path / PREVIOUS, "zip")
    with pytest.raises(ResumeError) as e:
        load_newest(tmp_path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("gso-run: cannot resume: no readable checkpoint: ")
    assert f"{ck} is unreadable (its content does not match its checksum (damaged))" in msg
    assert f"{tmp_path / PREVIOUS} is unreadable (" in msg


class Planted:
    """A foreign object: unpickling it calls ``call(arg)``, which writes ``marker``."""

    def __init__(self, how: str, marker: Path) -> None:
        self.how, self.marker = how, marker

    def __reduce__(self):
        if self.how == "os.system":
            return os.system, (f"touch '{self.marker}'",)
        return exec, (f"open({str(self.marker)!r}, 'w').close()",)


@pytest.mark.parametrize("how", ["os.system", "exec"])
def test_checkpoint_with_a_foreign_object_is_refused_and_nothing_runs(tmp_path, monkeypatch, capsys,
                                                                      how) -> None:
    run, marker = tmp_path / "run", tmp_path / "marker"
    kill_at(monkeypatch, 120)
    R.run(cfg(*BASE), run)
    monkeypatch.delenv("GSO_TEST_KILL_STEP")
    good = (run / PREVIOUS).read_bytes()
    for name in (CHECKPOINT, PREVIOUS):
        ck = torch.load(run / name, weights_only=False)
        ck["planted"] = Planted(how, marker)
        write_checkpoint(run / name, ck, keep_previous=False)  # even with a valid checksum
    with pytest.raises(ResumeError) as e:
        R.run(cfg(*BASE, "resume=true"), run)
    assert not marker.exists()  # the planted call never ran
    msg = str(e.value)
    assert "\n" not in msg and f"{run / CHECKPOINT} is unreadable (it holds a pickled object that " \
        "is not part of a checkpoint (" in msg and f"{run / PREVIOUS} is unreadable (" in msg
    assert "refused by torch.load(weights_only=True) and not built" in msg
    (run / PREVIOUS).write_bytes(good)  # one good checkpoint left: the run resumes from it
    capsys.readouterr()
    R.run(cfg(*BASE, "resume=true"), run)
    assert f"of {PREVIOUS}, the newest readable" in capsys.readouterr().out
    assert json.loads((run / "metrics.json").read_text())["status"] == "completed"
    assert not marker.exists()


# ------------------------------------------------------------------ subprocess: SIGKILL, sweeps


def _conf_copy(tmp_path: Path) -> Path:
    conf = tmp_path / "conf"
    shutil.copytree(CONF, conf)
    (conf / "robot" / "kill_ring.yaml").write_text("_target_: test_reliability.KillRobot\nsegments: 4\n")
    return conf


def gso_run(*args: str, conf: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    e = dict(os.environ, GSO_CONF_DIR=str(conf), PYTHONPATH=f"{TESTS}{os.pathsep}{REPO}")
    for k in ("HYDRA_FULL_ERROR", "GSO_TEST_KILL_STEP", "GSO_TEST_KILL_SEED"):
        e.pop(k, None)
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "sims.runner", *args], cwd=conf.parent, env=e,
                          capture_output=True, text=True, timeout=300)


def test_sigkill_loses_at_most_the_time_since_the_checkpoint(tmp_path) -> None:
    conf = _conf_copy(tmp_path)
    run = tmp_path / "run"
    r = gso_run(*BASE, f"hydra.run.dir={run}", conf=conf,
                env={"GSO_TEST_KILL_STEP": "237", "GSO_TEST_KILL_SIG": "SIGKILL"})
    assert r.returncode == -signal.SIGKILL
    assert not (run / "metrics.json").exists()
    ck = torch.load(run / "checkpoint.pt", weights_only=False)
    assert ck["step"] == 200  # the last checkpoint (every 0.5 s) before step 237
    assert not list(run.glob("*.tmp"))
    r = gso_run(*BASE, f"hydra.run.dir={run}", "resume=true", conf=conf)
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stdout
    R.run(cfg(*BASE), tmp_path / "ref")
    assert_same_run(tmp_path / "ref", run)


def test_sweep_resume_skips_finished_and_resumes_interrupted(tmp_path) -> None:
    conf = _conf_copy(tmp_path)
    sweep = tmp_path / "sweep"
    args = ("-m", *[a for a in BASE if not a.startswith("seed")], "seed=1,2",
            "hydra.launcher.n_jobs=1", f"hydra.sweep.dir={sweep}")
    r = gso_run(*args, conf=conf, env={"GSO_TEST_KILL_STEP": "170", "GSO_TEST_KILL_SEED": "2"})
    assert r.returncode == 0, r.stderr
    job1, job2 = (next(sweep.glob(f"*seed={s}*")) for s in (1, 2))  # jobs named by overrides
    assert json.loads((job1 / "metrics.json").read_text())["status"] == "completed"
    assert json.loads((job2 / "metrics.json").read_text())["status"].startswith("interrupted")
    done0 = (job1 / "metrics.json").stat().st_mtime_ns
    r = gso_run(*args, "resume=true", conf=conf)
    assert r.returncode == 0, r.stderr
    assert "already completed" in r.stdout and "resuming" in r.stdout
    assert (job1 / "metrics.json").stat().st_mtime_ns == done0
    R.run(cfg(*[a for a in BASE if not a.startswith("seed")], "seed=2"), tmp_path / "ref")
    assert_same_run(tmp_path / "ref", job2)


# ------------------------------------------------------------------ numerical faults


def test_sensor_nan_hold_is_counted_and_kept_out_of_the_agent(tmp_path) -> None:
    R.run(cfg("robot=nan_ring", "duration=2", "progress=false", "figure_every=0"), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "completed"
    assert m["nonfinite_sensor_values"] == len([n for n in range(50, 201) if n % 7 == 0])
    ck = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    for k, v in ck["agent"].items():
        if isinstance(v, torch.Tensor) and v.is_floating_point():
            assert torch.isfinite(v).all(), k  # never propagated into C or A


def test_sensor_nan_raise_stops_with_a_clear_error_and_keeps_the_data(tmp_path) -> None:
    R.run(cfg("robot=nan_ring", "controller.nonfinite=raise", "duration=2", "progress=false",
              "figure_every=0"), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"].startswith("error at t=0.56s") and "NaN" in m["status"]
    ts = np.load(tmp_path / "timeseries.npz")
    assert ts["v"].size == m["steps"] == 56 and np.isfinite(ts["v"]).all()


def test_physics_blow_up_stops_that_robot_only(tmp_path) -> None:
    R.run(cfg("robot=explode_ring", "batch_size=2", "duration=2", "progress=false", "figure_every=0",
              "checkpoint_every=0.5"), tmp_path)
    m0 = json.loads((tmp_path / "b0" / "metrics.json").read_text())
    m1 = json.loads((tmp_path / "b1" / "metrics.json").read_text())
    assert m0["status"] == "completed" and m0["steps"] == 200
    assert m1["status"].startswith("physics blow-up: ring closure gap 1 m") and "t=1.20s" in m1["status"]
    ts = np.load(tmp_path / "b1" / "timeseries.npz")
    assert ts["v"].size == m1["steps"] == 120
    good = torch.load(tmp_path / "checkpoint_last_good.pt", weights_only=False)
    assert good["step"] == 100 and list(good["status"]) == ["completed", "completed"]
    assert (tmp_path / "motors.f64").exists()  # kept: the last good checkpoint can be resumed


def test_resume_after_a_fault_keeps_the_stopped_robot_stopped(tmp_path, monkeypatch) -> None:
    args = ("robot=explode_ring", "batch_size=2", "duration=2", "progress=false", "figure_every=0",
            "checkpoint_every=0.5")
    R.run(cfg(*args), tmp_path / "ref")
    kill_at(monkeypatch, 163)
    R.run(cfg(*args), tmp_path / "run")
    monkeypatch.delenv("GSO_TEST_KILL_STEP")
    R.run(cfg(*args, "resume=true"), tmp_path / "run")
    for b in range(2):
        assert_same_run(tmp_path / "ref" / f"b{b}", tmp_path / "run" / f"b{b}")


def test_diverging_agent_is_stopped_with_its_last_good_checkpoint(tmp_path) -> None:
    R.run(cfg("robot=amplify_ring", "duration=3", "progress=false", "figure_every=0",
              "checkpoint_every=0.5"), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"].startswith("diverged: ") and m["steps"] < 300
    ts = np.load(tmp_path / "timeseries.npz")
    assert ts["v"].size == m["steps"]
    good = torch.load(tmp_path / "checkpoint_last_good.pt", weights_only=False)
    assert good["step"] <= m["steps"] and good["status"] == ["completed"]


def test_max_param_bound(tmp_path) -> None:
    R.run(cfg("robot=fake_ring", "duration=3", "progress=false", "figure_every=0",
              "faults.max_param=0.6"), tmp_path)
    st = json.loads((tmp_path / "metrics.json").read_text())["status"]
    assert st.startswith("diverged: max |C| = ") and "faults.max_param = 0.6" in st


# ------------------------------------------------------------------ config and disk


@pytest.mark.parametrize(
    ("overrides", "match"),
    [
        (("robot=armband", "robot.servo_kp=27", "robot.physics_dt=0.005"), "stable limit 0.0025"),
        (("robot=armband", "robot.physics_dt=0.003"), "whole substeps"),
        (("robot=twowheeled", "robot.physics_dt=0.02"), r"robot.physics_dt"),
        (("controller.nonfinite=ignore",), "controller.nonfinite"),
        (("faults.max_speed=0",), "faults.max_speed"),
    ],
)
def test_unstable_or_bad_values_are_config_errors(overrides, match) -> None:
    with pytest.raises(ConfigError, match=match):
        validate(cfg(*overrides))


def test_unstable_physics_dt_exits_before_writing(tmp_path) -> None:
    out = tmp_path / "outputs" / "bad"
    r = gso_run("robot.servo_kp=27", "robot.physics_dt=0.005", f"hydra.run.dir={out}",
                conf=CONF)
    assert r.returncode != 0 and "physics_dt=null (auto) or <= 0.0025" in r.stderr
    assert "Traceback" not in r.stderr and not out.exists()


def test_full_disk_or_unwritable_dir_fails_at_start(tmp_path, monkeypatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ConfigError, match="not writable"):
        R.run(cfg(*BASE), blocker / "run")
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=10_000_000))
    with pytest.raises(ConfigError, match=r"only 10 MB free.*faults.min_free_mb"):
        R.run(cfg(*BASE), tmp_path / "run")
    assert not any((tmp_path / "run").iterdir())  # nothing written


def test_fault_checks_name_only_the_robot_with_a_non_finite_parameter() -> None:
    """One check over all of the agent's batched tensors (of any shape and float dtype) still
    stops only the robot whose own entries are not finite."""
    from sims.runner.faults import FaultBounds, FaultChecks

    class Agent(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("C", torch.zeros(3, 2, 2, dtype=torch.float64))
            self.register_buffer("h", torch.zeros(3, 2, dtype=torch.float32))
            self.register_buffer("shared", torch.zeros(2, 2))  # not batched: not checked

    st = FakeRobot(batch_size=3).state()
    for name, index in (("C", (1, 0, 1)), ("h", (2, 1))):
        agent = Agent()
        getattr(agent, name)[index] = float("inf")
        agent.shared[0, 0] = float("nan")
        why = FaultChecks(agent, 3, FaultBounds()).reasons({}, st)
        bad = index[0]
        assert why[bad] == "diverged: non-finite agent parameters", (name, why)
        assert all(w is None for b, w in enumerate(why) if b != bad), (name, why)
