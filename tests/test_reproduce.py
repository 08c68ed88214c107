"""gso-reproduce (sims/reproduce): the plan, the scheduler, resume, the options, the estimate.

The plan is checked against the experiment files read here on their own (not through the plan's
Hydra parsing); the scheduler and the calibration run on fake runs and a fake clock, so nothing
here simulates a robot except the one slow test, which interrupts and resumes a real tiny run.
"""

from __future__ import annotations

import json
import math
import re
import signal
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml

from sims.reproduce import calibrate as cal
from sims.reproduce import cli
from sims.reproduce.plan import FIGURES, Task, build_plan, task_dir
from sims.reproduce.schedule import GsoRun, gso_run_command, makespan, run_state, schedule

CONF = Path(__file__).resolve().parent.parent / "conf" / "experiment"


def _values(spec: str) -> list[str]:
    m = re.fullmatch(r"range\((\d+),(\d+)\)", str(spec).replace(" ", ""))
    if m:
        return [str(i) for i in range(int(m.group(1)), int(m.group(2)))]
    return [v.strip() for v in str(spec).split(",")]


def _sweep(fig: str) -> tuple[str, list[str], list[int], float]:
    d = yaml.safe_load((CONF / f"{fig}.yaml").read_text())
    params = d["hydra"]["sweeper"]["params"]
    (key,) = [k for k in params if k != "seed"]
    return key, _values(params[key]), [int(s) for s in _values(params["seed"])], float(d["duration"])


@pytest.fixture(scope="module")
def full_plan() -> list[Task]:
    return build_plan()


def test_plan_covers_every_figure_sweep_exactly(full_plan: list[Task]) -> None:
    assert sorted({t.figure for t in full_plan}) == sorted(FIGURES)
    expected_runs = {"fig2": 30, "fig4": 40, "fig5": 40, "fig6a": 280, "fig6b": 180}
    for fig in FIGURES:
        key, values, seeds, duration = _sweep(fig)
        tasks = [t for t in full_plan if t.figure == fig]
        pairs = Counter((dict(t.value)[key], s) for t in tasks for s in t.seeds)
        assert set(pairs) == {(v, s) for v in values for s in seeds}, fig
        assert set(pairs.values()) == {1}, f"{fig}: a (value, seed) pair planned twice"
        assert sum(t.robots for t in tasks) == len(values) * len(seeds) == expected_runs[fig]
        for t in tasks:
            assert t.duration == duration
            ov = t.overrides
            assert f"experiment={fig}" in ov and f"{key}={dict(t.value)[key]}" in ov
            assert f"seed={t.seeds[0]}" in ov and f"batch_size={t.robots}" in ov
            assert list(t.seeds) == list(range(t.seeds[0], t.seeds[0] + t.robots))
            offset = seeds.index(t.seeds[0])
            assert (f"robot.lane_offset={offset}" in ov) == (offset > 0)
            assert t.robots <= 10
    names = [(t.figure, t.name) for t in full_plan]
    assert len(set(names)) == len(names)
    engines = {t.figure: "robot.engine=mujoco" in t.overrides for t in full_plan}
    assert engines == {"fig2": False, "fig4": True, "fig5": True, "fig6a": True, "fig6b": True}
    classes = {t.cost_class for t in full_plan if t.figure == "fig6b"}
    assert len(classes) == 9 and any("m=40" in c for c in classes)


def test_plan_scale_fewer_seeds_shorter_runs_past_the_onset() -> None:
    for scale in (0.02, 0.5):
        plan = build_plan(scale=scale)
        for fig in FIGURES:
            _, values, seeds, duration = _sweep(fig)
            quick = yaml.safe_load((CONF / f"{fig}_quick.yaml").read_text())
            tasks = [t for t in plan if t.figure == fig]
            n = max(1, round(len(seeds) * scale))
            assert sum(t.robots for t in tasks) == len(values) * n
            assert {s for t in tasks for s in t.seeds} == set(seeds[:n])
            (T,) = {t.duration for t in tasks}
            assert T == max(float(quick["duration"]), duration * scale) < duration
            if fig == "fig5":
                (sw,) = {o for t in tasks for o in t.overrides if o.startswith("teacher.switch_every=")}
                period = int(sw.split("=")[1])
                assert quick["teacher"]["switch_every"] <= period <= 30000
                assert period * 0.01 < T  # at least one switch inside the run


def _task(name: str, cost: float, figure: str = "figX", robots: int = 1) -> Task:
    return Task(figure=figure, name=name, overrides=(f"x={name}",), value=(), seeds=tuple(range(robots)),
                duration=float(cost), cost_class=f"c{robots}")


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0
        self.polls = 0

    def polled(self) -> None:
        self.polls += 1
        assert self.polls < 100_000, "the scheduler polls without waiting (spins)"

    def __call__(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += s


class _Fake:
    """A run that ends ``length`` seconds of the fake clock after its start."""

    def __init__(self, clock: _Clock, length: float, log: list, name: str) -> None:
        self.clock, self.end, self.log, self.name = clock, clock.t + length, log, name
        self.interrupted = False

    def poll(self) -> int | None:
        self.clock.polled()
        return 0 if self.clock.t >= self.end else None

    def interrupt(self) -> None:
        self.interrupted = True

    def wait(self) -> int:
        return 0


def test_scheduler_longest_first_and_keeps_every_worker_busy() -> None:
    costs = [3.0, 40.0, 7.0, 12.0, 5.0, 25.0, 1.0, 9.0]
    tasks = [_task(f"t{i}", c) for i, c in enumerate(costs)]
    clock, started, handles = _Clock(), [], []
    busy: list[tuple[int, int]] = []

    def start(t: Task) -> _Fake:
        started.append(t.duration)
        handles.append(_Fake(clock, t.duration, [], t.name))
        return handles[-1]

    def sleep(s: float) -> None:
        # whenever the scheduler waits, min(3, runs not yet ended) are running
        running = sum(clock.t < h.end for h in handles)
        unfinished = len(tasks) - sum(clock.t >= h.end for h in handles)
        busy.append((running, min(3, unfinished)))
        clock.sleep(s)

    res = schedule(tasks, 3, start, cost=lambda t: t.duration, clock=clock, sleep=sleep, poll_s=1.0)
    assert started == sorted(costs, reverse=True)
    assert len(res) == len(tasks) and all(r.returncode == 0 for r in res)
    assert busy and all(r == want for r, want in busy), busy
    # its wall time is the longest-first makespan (40 | 25+7+5+1 | 12+9+3), to the poll step
    assert clock.t == pytest.approx(makespan(costs, 3), abs=1.0)
    assert makespan(costs, 3) == 40.0 and makespan(costs, 1) == sum(costs)


def test_scheduler_fills_a_freed_worker_at_once() -> None:
    tasks = [_task("a", 10.0), _task("b", 2.0), _task("c", 2.0), _task("d", 2.0)]
    clock, starts = _Clock(), {}

    def start(t: Task) -> _Fake:
        starts[t.name] = clock.t
        return _Fake(clock, t.duration, [], t.name)

    schedule(tasks, 2, start, cost=lambda t: t.duration, clock=clock, sleep=clock.sleep, poll_s=1.0)
    # a runs 0-10 on one worker; b, c, d follow each other on the other without a gap
    assert starts == {"a": 0.0, "b": 0.0, "c": 2.0, "d": 4.0}


def test_interrupt_stops_running_tasks_cleanly() -> None:
    clock = _Clock()
    handles: list[_Fake] = []

    def start(t: Task) -> _Fake:
        handles.append(_Fake(clock, 100.0, [], t.name))
        return handles[-1]

    def sleep(s: float) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        schedule([_task("a", 5.0), _task("b", 5.0), _task("c", 1.0)], 2, start,
                 cost=lambda t: t.duration, clock=clock, sleep=sleep)
    assert len(handles) == 2 and all(h.interrupted for h in handles)


def _metrics(d: Path, status: str = "completed", **kw: float) -> None:
    d.mkdir(parents=True, exist_ok=True)
    (d / "metrics.json").write_text(json.dumps({"status": status, **kw}))


def test_resume_keeps_finished_runs_and_continues_unfinished(tmp_path: Path) -> None:
    plan = build_plan(("fig4",))[:4]
    out = tmp_path / "rep"
    done, partial, broken_batch, new = plan
    for b in range(done.robots):
        _metrics(task_dir(out, done) / f"b{b}")
    d = task_dir(out, partial)
    for b in range(partial.robots):
        _metrics(d / f"b{b}", status="interrupted at t=300.00s (SIGINT)")
    (d / "checkpoint.pt").write_bytes(b"x")
    _metrics(task_dir(out, broken_batch) / "b0")  # a batch with one robot's metrics: not done
    states = {t: run_state(task_dir(out, t), t.robots) for t in plan}
    assert [states[t] for t in plan] == ["done", "partial", "new", "new"]
    started: list[Task] = []
    clock = _Clock()

    def start(t: Task) -> _Fake:
        started.append(t)
        return _Fake(clock, 1.0, [], t.name)

    factors = {t.cost_class: cal.Factor(0.5, 10.0) for t in plan}
    progress = cli.run_plan(plan, states, out, 2, factors, start=start, clock=clock,
                            sleep=clock.sleep)
    assert {t.name for t in started} == {partial.name, broken_batch.name, new.name}
    assert progress.runs == progress.total_runs == 20 and not progress.failed
    cmd = gso_run_command(partial, task_dir(out, partial))
    assert cmd[-1] == "resume=true" and f"hydra.run.dir='{task_dir(out, partial)}'" in cmd
    assert GsoRun(out).log_file(partial).parent == out / "fig4" / "logs"


@pytest.mark.parametrize("argv, words", [
    (["--figures", "fig3"], ["fig3", "fig2, fig4, fig5, fig6a, fig6b"]),
    (["--figures", "fig4,fig6c"], ["fig6c", "allowed: fig2"]),
    (["--scale", "0"], ["--scale=0", "(0, 1]"]),
    (["--scale", "1.5"], ["--scale=1.5", "(0, 1]"]),
    (["--scale", "abc"], ["--scale=abc", "(0, 1]"]),
    (["--scale", "0.1", "--write-docs"], ["--write-docs", "--scale=1"]),
    (["--set", "seed=3"], ["seed", "plan's own key"]),
    (["--jobs", "0"], ["--jobs=0"]),
])
def test_bad_options_are_one_line(argv: list[str], words: list[str], tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:  # (--dry-run: broken checks print a plan, never run)
        cli.main([*argv, "--dry-run", "--out", str(tmp_path / "o")])
    assert e.value.code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gso-reproduce: "), err
    for w in words:
        assert w in err
    assert not (tmp_path / "o").exists()


def test_bad_set_value_is_gso_runs_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        cli.main(["--figures", "fig4", "--set", "robot.engine=bullet", "--dry-run",
                  "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "robot.engine" in err and "fig4" in err, err


def test_estimate_comes_from_the_measured_calibration(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """The calibration's runs are fake, and so is its clock: each class's run reports its loop's
    wall time in metrics.json and ends after a known time; the factors, the cache and the
    estimate follow from those measurements alone."""
    plan = build_plan(("fig6b",))
    out = tmp_path / "rep"
    loop_wall = {c: 0.1 * (1 + i) for i, c in enumerate(sorted({t.cost_class for t in plan}))}
    clock = _Clock()

    def measured(scale: float):
        def start(t: Task) -> _Fake:
            d = task_dir(out, t)
            m = dict(sim_seconds=t.duration, wall_seconds=scale * loop_wall[t.cost_class] * t.robots * t.duration)
            for b in range(t.robots):
                _metrics(d / f"b{b}", "completed", **m)
            h = _Fake(clock, m["wall_seconds"] + 7.0, [], t.name)  # 7 s of start-up
            h.cpu_seconds = (m["wall_seconds"] + 7.0) / scale  # type: ignore[attr-defined]
            return h
        return start

    f1 = cli._calibrate(plan, out, 2, 5.0, False, start=measured(1.0), clock=clock, sleep=clock.sleep)
    for c, w in loop_wall.items():
        assert f1[c].factor == pytest.approx(w)
        assert f1[c].overhead == pytest.approx(7.0, abs=0.6)  # the clock polls every 0.5 s
    assert cal.load_cache(out) == f1 and json.loads((out / cal.CALIBRATION_FILE).read_text())
    est = cal.estimate(plan, f1, 2)
    costs = [loop_wall[t.cost_class] * t.robot_seconds + f1[t.cost_class].overhead for t in plan]
    assert est["total"]["wall_seconds"] == pytest.approx(makespan(costs, 2))
    assert est["total"]["worker_seconds"] == pytest.approx(sum(costs))
    assert est["figures"]["fig6b"]["robots"] == 180
    # cached: no run the second time; recalibrated on a machine twice as slow: twice the loop cost
    assert cli._calibrate(plan, out, 2, 5.0, False, start=None) == f1
    f2 = cli._calibrate(plan, out, 2, 5.0, True, start=measured(2.0), clock=clock, sleep=clock.sleep)
    est2 = cal.estimate(plan, f2, 2)
    loop1 = est["total"]["worker_seconds"] - sum(f1[t.cost_class].overhead for t in plan)
    loop2 = est2["total"]["worker_seconds"] - sum(f2[t.cost_class].overhead for t in plan)
    assert loop2 == pytest.approx(2 * loop1, rel=1e-9)
    # its processes got half a core each (wall = 2 x CPU): on free cores half the wall time
    assert all(f.contention == pytest.approx(2.0, rel=0.1) for f in f2.values())
    free = [cal.predict(t, f2) / f2[t.cost_class].contention for t in plan]
    assert est2["total"]["wall_seconds_free"] == pytest.approx(makespan(free, 2))
    assert est2["total"]["wall_seconds_free"] < 0.55 * est2["total"]["wall_seconds"]
    text = cal.format_estimate(est2, f2)
    assert "fig6b" in text and "total" in text and "m=40" in text
    capsys.readouterr()


@pytest.mark.slow
def test_real_run_interrupted_then_resumed(tmp_path: Path) -> None:
    """A real tiny gso-run (MuJoCo, 6 simulated s, checkpoints every 1 s): interrupted by SIGINT
    after its first checkpoint, then the scheduler continues it from there to completion."""
    task = Task(figure="fig4", name="gamma=0.01,seeds=1-1",
                overrides=("experiment=fig4", "robot.engine=mujoco", "progress=false",
                           "figure_every=0", "duration=6", "checkpoint_every=1",
                           "guidance.gamma=0.01", "seed=1", "batch_size=1"),
                value=(("guidance.gamma", "0.01"),), seeds=(1,), duration=6.0, cost_class="c")
    out = tmp_path / "rep"
    d = task_dir(out, task)
    h = GsoRun(out)(task)
    t0 = time.monotonic()
    while not (d / "checkpoint.pt").is_file() and h.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    h.interrupt()
    assert h.wait() in (0, 130, -signal.SIGINT)
    assert run_state(d) == "partial"
    res = schedule([task], 1, GsoRun(out), cost=lambda t: 1.0)
    assert res[0].returncode == 0 and run_state(d) == "done"
    m = json.loads((d / "metrics.json").read_text())
    assert m["status"] == "completed" and m["sim_seconds"] == pytest.approx(6.0)
    assert "resuming" in GsoRun(out).log_file(task).read_text()


@pytest.mark.parametrize("report, figure, expected, names", [
    ("fig2", "fig2", [True, True, True, True], {}),
    ("fig4_full_unclipped", "fig4", [True, True, False, True], {}),
    ("fig4_mujoco", "fig4", [True, True, True, True], {}),
    ("fig5_full", "fig5", [True, True], {}),
    ("fig5_mujoco", "fig5", [True, True], {}),
    # Fig. 6a's second claim names the first l with full performance, as the README says
    ("fig6a_full", "fig6a", [True, False], {1: "is ≤ 9: l = 11"}),
    ("fig6a_mujoco", "fig6a", [True, False], {1: "is ≤ 9: l = 12"}),
    ("fig6b_full", "fig6b", [False, True, True], {}),
    ("fig6b_mujoco", "fig6b", [False, True, True], {}),
])
def test_verdicts_on_the_committed_paper_size_summaries(report: str, figure: str,
                                                        expected: list[bool],
                                                        names: dict[int, str]) -> None:
    """The verdict table reads the README's hand-written verdicts off the committed summaries
    (e.g. Fig. 6a: the start falls with l, but 85 % of l = 13's distance only from l = 11 or 12)."""
    from sims.report import load_summary
    from sims.reproduce.verdicts import verdict_table, verdicts

    _, rows = load_summary(CONF.parent.parent / "docs" / "reproduction" / report)
    got = verdicts(figure, rows)
    assert [ok for _, _, ok in got] == expected, got
    table = verdict_table(figure, rows)
    assert table.count("\n") == len(expected) + 1
    for i, text in names.items():
        assert got[i][1].endswith(text), got[i]
    # without the measure a claim is n/a, never "holds"
    empty = [{"value": r["value"]} for r in rows]
    assert all(ok is not True for _, _, ok in verdicts(figure, empty))


def test_spearman() -> None:
    from sims.reproduce.verdicts import spearman

    assert spearman([1, 2, 3, 4], [10, 20, 25, 100]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [5, 3, 2, 1]) == pytest.approx(-1.0)
    assert math.isnan(spearman([1, 2], [1, 2])) and math.isnan(spearman([1, 2, 3], [1, 1, 1]))


def test_a_second_reproduction_on_the_same_out_is_refused(tmp_path: Path) -> None:
    import os

    from sims.reproduce.plan import PlanError

    out = tmp_path / "rep"
    out.mkdir()
    (out / ".gso-reproduce.lock").write_text(f"{os.getppid()}\n")  # a live process
    with pytest.raises(PlanError, match="another gso-reproduce"):
        cli._lock(out)
    (out / ".gso-reproduce.lock").write_text("999999999\n")  # a dead one: taken over
    assert cli._lock(out).read_text().strip() == str(os.getpid())


def test_progress_bar_counts_runs_and_robot_hours() -> None:
    import io

    from sims.reproduce.schedule import Progress, Result

    tasks = [_task("a", 3600.0, robots=5), _task("b", 1800.0, robots=5), _task("c", 7200.0)]
    buf = io.StringIO()
    p = Progress(tasks, [tasks[2]], cost=lambda t: t.robot_seconds, file=buf, bar=True)
    p.tick([(tasks[0], 100.0)])
    p.finished(Result(tasks[1], 0, 9000.0))
    p.finished(Result(tasks[0], 3, 17000.0))
    p.close()
    text = buf.getvalue()
    assert "runs 1/11, robot-h 2.0/9.5" in text and "runs 11/11, robot-h 9.5/9.5" in text
    assert "FAILED (exit 3)" in text and [r.task.name for r in p.failed] == ["a"]


def test_each_figure_engine_in_one_table_printed_with_its_reason(
        full_plan: list[Task], tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from sims.reproduce import plan as plan_mod

    for t in full_plan:
        engine = plan_mod.FIGURE_ENGINES[t.figure]
        assert all(o in t.overrides for o in engine.overrides), t.name
        assert dict(t.engine)["robot.engine"] == ("mujoco" if engine.overrides else "pybullet")
    cli.main(["--dry-run", "--out", str(tmp_path / "o")])
    text = capsys.readouterr().out
    for fig, engine in plan_mod.FIGURE_ENGINES.items():
        assert f"{fig} engine: {engine.describe()}" in text
        assert engine.reason in engine.describe()
    assert ("fig6a engine: robot.engine=mujoco robot.physics_dt=0.0025 "
            "robot.integrator=implicitfast: ") in text
    # Figs. 4 and 5 on MuJoCo at its default step; back on PyBullet: one entry each
    (t,) = [t for t in full_plan if t.figure == "fig4" and t.name == "gamma=0.01,seeds=1-5"]
    assert "robot.engine=mujoco" in t.overrides and "robot.physics_dt=0.0025" not in t.overrides
    assert dict(t.engine) == {"robot.engine": "mujoco", "robot.physics_dt": "null",
                              "robot.integrator": "implicitfast"}
    monkeypatch.setitem(plan_mod.FIGURE_ENGINES, "fig4", plan_mod.PYBULLET)
    (t,) = [t for t in build_plan(("fig4",)) if t.name == "gamma=0.01,seeds=1-5"]
    assert not any(o.startswith("robot.engine=") for o in t.overrides)
    assert dict(t.engine)["robot.engine"] == "pybullet" and "pybullet" in t.cost_class


def _disk_config(d: Path, engine: str, dt: object = None, integrator: object = "implicitfast") -> None:
    d.mkdir(parents=True, exist_ok=True)
    (d / "config.yaml").write_text(yaml.safe_dump(
        {"robot": {"engine": engine, "physics_dt": dt, "integrator": integrator},
         "controller": {"eps_c": 0.1}}))


@pytest.mark.parametrize("figure_engine, disk, sets, refused", [
    ("fig4", ("mujoco", None), [], None),
    ("fig4", ("pybullet", None, None), [], "robot.engine=pybullet on disk, mujoco planned"),
    ("fig4", ("mujoco", None, None), [], "robot.integrator=null on disk, implicitfast planned"),
    ("fig6a", ("mujoco", 0.0025), [], None),
    ("fig6a", ("mujoco", None), [], "robot.physics_dt=null on disk, 0.0025 planned"),
    ("fig4", ("mujoco", None), ["--set", "controller.eps_c=0.2"],
     "controller.eps_c=0.1 on disk, 0.2 planned"),
])
def test_resume_refuses_runs_made_with_another_engine(
        figure_engine: str, disk: tuple[str, object], sets: list[str], refused: str | None,
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rep"
    plan = build_plan((figure_engine,), extra=tuple(sets[1::2]))
    done, partial = plan[0], plan[1]
    for b in range(done.robots):
        _metrics(task_dir(out, done) / f"b{b}")
        _disk_config(task_dir(out, done) / f"b{b}", *disk)
    (task_dir(out, partial) / "checkpoint.pt").parent.mkdir(parents=True)
    (task_dir(out, partial) / "checkpoint.pt").write_bytes(b"x")
    _disk_config(task_dir(out, partial) / "b0", *disk)
    argv = ["--figures", figure_engine, *sets, "--dry-run", "--out", str(out)]
    if refused is None:
        cli.main(argv)
        assert "1 done, 1 to resume" in capsys.readouterr().out
        return
    with pytest.raises(SystemExit) as e:
        cli.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 1 and err.count("\n") == 1 and err.startswith("gso-reproduce: "), err
    assert refused in err and str(task_dir(out, done)) in err and "(and 1 more runs)" in err
    # --estimate reads nothing of the runs: not refused
    assert not (out / cal.CALIBRATION_FILE).exists()


def test_calibration_runs_one_rolling_run_per_engine(full_plan: list[Task]) -> None:
    ctasks = cal.calibration_tasks(full_plan, 5.0, 70.0)
    assert len(ctasks) == len({t.cost_class for t in full_plan}) == 11
    rolling = {t.cost_class: t for t in ctasks if t.duration == 70.0}
    assert set(rolling) == {"twowheeled pybullet dt=0.01 B=5", "armband m=13 mujoco dt=default B=5",
                            "armband m=13 mujoco dt=0.0025 B=10"}
    gammas = {c: [o for o in t.overrides if o.startswith("guidance.gamma=")] for c, t in rolling.items()}
    assert gammas == {"twowheeled pybullet dt=0.01 B=5": ["guidance.gamma=0.1"],
                      "armband m=13 mujoco dt=default B=5": ["guidance.gamma=0.03"],
                      "armband m=13 mujoco dt=0.0025 B=10": ["guidance.gamma=0.01"]}
    for t in ctasks:
        assert t.overrides[-2:] == (f"duration={t.duration:g}", "checkpoint_every=0")
        assert sum(o.startswith("duration=") for o in t.overrides) == 1
    assert {t.duration for t in cal.calibration_tasks(full_plan, 5.0, 0.0)} == {5.0}
    # swept values all below ROLLING_GAMMA: raised to it, so the window is past the onset
    low = [Task("f", f"g{g}", ("experiment=f", f"guidance.gamma={g}", "batch_size=2"),
                (("guidance.gamma", g),), (1, 2), 600.0, "armband m=13 e B=2") for g in ("0", "0.003")]
    (r,) = cal.calibration_tasks(low, 5.0, 70.0)
    assert r.overrides == ("experiment=f", "batch_size=2", "guidance.gamma=0.01", "duration=70",
                           "checkpoint_every=0")


def _tb_events(d: Path, walls: list[tuple[int, float]]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    w = SummaryWriter(str(d / "tb"))
    for step, wall in walls:
        w.add_scalar("x", 1.0, global_step=step, walltime=wall)
    w.close()


def test_rolling_window_timed_by_cpu_time_past_the_onset(tmp_path: Path) -> None:
    """A fake rolling run: 70 s of 5 robots, dumps every 0.1 s; its process used 1 CPU-s per
    simulated s up to 40 s and 3 after (the ring rolling), and had half a core (wall = 2 × CPU).
    The window (50–70 s) costs 3 / 5 CPU-s per robot-s, 3 × its first 5 s; the group's other
    class (a short run) is scaled by that ratio."""
    t0, dt = 1.0e9, 0.01
    cpu_at = lambda t: t if t <= 40 else 40 + 3 * (t - 40)  # noqa: E731
    steps = list(range(0, 7001, 10))
    walls = [(s, t0 + 2 * cpu_at(s * dt)) for s in steps]
    samples = tuple((t0 + 2 * cpu_at(t / 2), cpu_at(t / 2)) for t in range(0, 141))  # every 1 s
    w = cal.window_cost(walls, samples, dt, 5, 50.0, 70.0)
    assert w is not None and (w.t0, w.t1) == (50.0, 70.0)
    assert w.cpu_factor == pytest.approx(3 / 5) and w.wall_factor == pytest.approx(6 / 5)
    early = cal.window_cost(walls, samples, dt, 5, 0.0, 5.0)
    assert early is not None and early.cpu_factor == pytest.approx(1 / 5)
    assert cal.window_cost(walls, samples[:1], dt, 5, 50.0, 70.0) is None

    from sims.reproduce.schedule import Result

    roll = Task("_calibration", "r", (), (), tuple(range(5)), 70.0, "armband m=13 mujoco dt=0.0025 B=5")
    short = Task("_calibration", "s", (), (), tuple(range(5)), 5.0, "armband m=40 mujoco dt=0.0025 B=5")
    other = Task("_calibration", "o", (), (), tuple(range(5)), 5.0, "armband m=13 pybullet dt=default B=5")
    dirs = {t.cost_class: tmp_path / t.name for t in (roll, short, other)}
    for b in range(5):
        _metrics(dirs[roll.cost_class] / f"b{b}", sim_seconds=70.0, wall_seconds=2 * cpu_at(70))
        _metrics(dirs[short.cost_class] / f"b{b}", sim_seconds=5.0, wall_seconds=10.0)
        _metrics(dirs[other.cost_class] / f"b{b}", sim_seconds=5.0, wall_seconds=10.0)
    _tb_events(dirs[roll.cost_class] / "b0", walls)
    results = [Result(roll, 0, 2 * cpu_at(70) + 8.0, cpu_at(70) + 4.0, samples),
               Result(short, 0, 18.0, 9.0), Result(other, 0, 18.0, 9.0)]
    f = cal.factors_from_runs(results, dirs, seconds=5.0, window=20.0)
    r = f[roll.cost_class]
    assert r.rolling == pytest.approx(3.0) and r.early == pytest.approx(2 / 5)  # its first 5 s
    assert r.factor / r.contention == pytest.approx(3 / 5)  # on a free core: the window's CPU cost
    assert r.contention == pytest.approx(2.0) and r.overhead == pytest.approx(8.0)
    s = f[short.cost_class]
    assert s.factor == pytest.approx(3 * 10.0 / 25) and s.early == pytest.approx(10.0 / 25)
    assert f[other.cost_class].rolling == 1.0  # another engine: not scaled
    assert f[other.cost_class].factor == pytest.approx(10.0 / 25)
    cal.save_cache(tmp_path, f, 2, 5.0)
    assert cal.load_cache(tmp_path) == f


def test_estimate_prints_each_figure_engine_first(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from sims.reproduce.plan import FIGURE_ENGINES

    out = tmp_path / "rep"
    plan = build_plan(("fig4", "fig6a"))
    cal.save_cache(out, {t.cost_class: cal.Factor(0.1, 5.0) for t in plan}, 2, 5.0)
    cli.main(["--figures", "fig4,fig6a", "--estimate", "--out", str(out)])
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[:2] == [f"gso-reproduce: {f} engine: {FIGURE_ENGINES[f].describe()}"
                         for f in ("fig4", "fig6a")]
    assert "predicted wall time" in text and not (out / "fig4").exists()


def test_index_of_one_figure_keeps_the_other_figures_sections(tmp_path: Path) -> None:
    """``--figures fig4`` after the whole paper rewrites fig4's section of reproduce.md and keeps
    fig5's as it was; a figure with an unfinished run is named, with no report."""
    from tests.test_report import fake_run

    def tasks(fig: str, gammas: tuple[float, ...]) -> list[Task]:
        return [Task(figure=fig, name=f"gamma={g},seeds={s}-{s}", overrides=(),
                     value=(("guidance.gamma", str(g)),), seeds=(s,), duration=30.0,
                     cost_class="c") for g in gammas for s in (1, 2)]

    out, docs = tmp_path / "out", tmp_path / "docs"
    fig4, fig5 = tasks("fig4", (0.0, 0.003)), tasks("fig5", (0.0, 0.01))
    for t in fig4 + fig5:
        value = float(dict(t.value)["guidance.gamma"])
        fake_run(task_dir(out, t), t.figure, value, t.seeds[0])
    cli._report(fig4 + fig5, out, docs, (8, 120.0))
    first = (docs / "reproduce.md").read_text()
    sections = cli._index_sections(first)
    assert list(sections) == ["fig4", "fig5"]
    assert "ran 8 of its 8 runs in 2.0 min wall" in first
    for fig in ("fig4", "fig5"):
        text = "\n".join(sections[fig])
        assert f"from `{out / fig}`: 4 runs × 30 s (4 processes)" in text
        assert "status: completed 4." in text and "| the paper's claim |" in text
        assert (docs / fig / "summary.md").is_file()

    (task_dir(out, fig4[0]) / "metrics.json").unlink()  # fig4 now has an unfinished run
    notes = cli._report(fig4, out, docs, None)
    again = (docs / "reproduce.md").read_text()
    sections2 = cli._index_sections(again)
    assert list(sections2) == ["fig4", "fig5"]
    assert sections2["fig5"] == sections["fig5"]
    assert "Not reported: 1 of 4 runs not finished" in "\n".join(sections2["fig4"])
    assert notes == ["fig4: 1 of 4 runs not finished, no report"]
    assert "Kept from the index written before: fig5." in again and "this invocation ran" not in again
