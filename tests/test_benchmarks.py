"""``make bench``'s goals (benchmarks/goals.py) judged on fabricated numbers: met / not met and
the "where the time goes" text. No timing here."""

from __future__ import annotations

from pathlib import Path

import pytest

from benchmarks import goals


def _parts(physics: float, robot: float, agent: float, loop: float, closed: float = 20.0,
           control_dt: float = 0.01) -> dict[str, float]:
    total = physics + robot + agent + loop
    return {"physics": physics, "robot": robot, "agent": agent, "loop": loop, "closed": closed,
            "cpu_rate": 1e6 * control_dt / total}


def test_per_core_met_at_60_per_cpu_second() -> None:
    g = goals.per_core_goal({16: _parts(100, 30, 20, 10)})  # 160 µs: 62.5 sim-s/s
    assert g.met is True
    assert "62.5 per CPU second at B = 16" in g.measured
    assert g.where == ""
    assert g.lines()[0].startswith("  [met    ]")


def test_per_core_not_met_says_what_the_physics_leaves() -> None:
    g = goals.per_core_goal({16: _parts(156, 45, 32, 10)})  # 243 µs: 41.2 sim-s/s
    assert g.met is False
    assert "41.2 per CPU second" in g.measured
    assert "physics 156 µs of 243 per robot-step (robot 45, agent 32, loop 10)" in g.where
    assert "at 167 µs (= 60 sim-s/s) the physics alone would leave 11 µs for the rest, now 87" \
        in g.where
    lines = g.lines()
    assert lines[0].startswith("  [NOT met]") and "where:" in lines[1]


def test_per_core_not_met_when_the_physics_alone_is_over_the_budget() -> None:
    g = goals.per_core_goal({16: _parts(256, 46, 31, 57)})
    assert g.met is False
    assert "the physics alone is 89 µs above it" in g.where
    assert "leave" not in g.where


def test_per_core_reads_the_best_batch_of_at_least_16() -> None:
    fast_b1 = _parts(50, 10, 10, 10)  # 80 µs at B = 1 does not count
    g = goals.per_core_goal({1: fast_b1, 16: _parts(200, 40, 30, 30), 64: _parts(130, 20, 5, 10)})
    assert g.met is True and "at B = 64" in g.measured
    assert goals.per_core_goal({1: fast_b1}).met is None


def _row(way: str, B: int, ratio: float, used: float | None = None,
         bound: float | None = None) -> goals.Scaling:
    return goals.Scaling(way, B, 2, ratio, used, bound, load=3.5)


def test_scaling_met_when_the_best_way_reaches_it_at_every_batch() -> None:
    rows = [_row("mujoco threads=2", 16, 1.4, 1.5, 1.45), _row("mujoco workers=2", 16, 1.85, 1.9),
            _row("mujoco threads=2", 64, 1.5, 1.6, 1.55), _row("mujoco workers=2", 64, 1.9, 2.0)]
    g = goals.scaling_goal(rows, cores=2)
    assert g.met is True
    assert "B = 16: 1.85x (mujoco workers=2)" in g.measured
    assert "B = 64: 1.90x (mujoco workers=2)" in g.measured


def test_scaling_not_met_says_what_each_way_reached_and_why() -> None:
    rows = [_row("mujoco threads=2", 16, 1.35, 1.42, 1.41), _row("mujoco workers=2", 16, 1.62, 1.7),
            _row("mujoco workers=2", 64, 1.95, 2.0)]
    g = goals.scaling_goal(rows, cores=2)
    assert g.met is False
    assert "workers=2 at B = 16: 1.62x, the run got 1.70 of 2 cores at load 3.5" in g.where
    assert "threads=2 at B = 16: 1.35x" in g.where
    assert "at most 1.41x on free cores" in g.where
    assert "B = 64" not in g.where  # met there


def test_scaling_not_met_names_the_machines_own_ceiling() -> None:
    """Where the goal is not met the machine's ceiling is named; below the goal it says no
    split can reach it here; a met goal needs no ceiling."""
    rows = [_row("mujoco workers=2", 16, 1.62, 1.7)]
    low = goals.scaling_goal(rows, cores=2, ceiling=1.71)
    assert low.met is False
    assert low.where.endswith("this machine gives 1.71x for 2 independent copies of the bare "
                              "physics, below the goal's 1.8x: no split of a run can reach it here")
    high = goals.scaling_goal(rows, cores=2, ceiling=1.97, ceiling_load=0.4)
    assert high.where.endswith("gives 1.97x for 2 independent copies of the bare physics "
                               "(at load 0.4)")
    assert "no split" not in high.where
    assert "this machine" not in goals.scaling_goal(rows, cores=2).where
    assert goals.scaling_goal([_row("mujoco workers=2", 16, 1.85, 1.9)], cores=2,
                              ceiling=1.5).where == ""


def test_scaling_not_measurable_on_one_core_and_target_per_core() -> None:
    assert goals.scaling_goal([], cores=1).met is None
    g = goals.scaling_goal([goals.Scaling("mujoco workers=4", 16, 4, 3.5)], cores=4)
    assert ">= 3.6x" in g.name and g.met is False


def _estimate(free_h: float) -> dict[str, object]:
    def fig(free: float, worker: float, longest: float) -> dict[str, float]:
        return {"wall_seconds_free": free * 3600, "worker_seconds": worker * 3600,
                "longest_seconds": longest * 60}

    return {"jobs": 2,
            "total": {"wall_seconds_free": free_h * 3600, "wall_seconds": 1.5 * free_h * 3600,
                      "worker_seconds": 2 * free_h * 3600},
            "figures": {"fig2": fig(0.2, 0.5, 20), "fig4": fig(1.6, 3.0, 40),
                        "fig6a": fig(0.8, 1.5, 10)}}


def test_reproduction_goal_met_and_not_met() -> None:
    assert goals.reproduction_goal(_estimate(1.9)).met is True
    g = goals.reproduction_goal(_estimate(4.1))
    assert g.met is False
    assert "predicted 4.10 h on 2 free cores (6.15 h at the calibration's load)" in g.measured
    assert g.where.startswith("each figure alone on 2 free cores: fig4 1.60 h (3.00 worker-h at "
                              "the calibration's load, longest run 40 min), fig6a 0.80 h")
    assert g.where.index("fig6a") < g.where.index("fig2")
    assert g.where.endswith("; 2.10 h over the goal in all")
    assert goals.reproduction_goal(None).met is None
    kinds = {"armband m=13 mujoco": 1800.0, "armband m=13 pybullet": 5400.0, "twowheeled": 3600.0}
    g = goals.reproduction_goal({**_estimate(4.1), "kinds": kinds})
    assert ("the dearest kinds of run: armband m=13 pybullet 1.50 worker-h (50%), twowheeled "
            "1.00 worker-h (33%); 2.10 h over") in g.where


@pytest.mark.parametrize(("cap", "gap", "met", "where"), [
    (0.005, 0.003, True, ""),
    (0.13, 0.003, False, "the cap acts at 13.0 %"),
    (0.0, 0.015, False, "the ring opens by 15.0 mm"),
])
def test_closure_goal(cap: float, gap: float, met: bool, where: str) -> None:
    g = goals.closure_goal({"cap_share": cap, "gap": gap})
    assert g.met is met
    assert where in g.where


def test_closure_not_measured_says_where_it_is() -> None:
    g = goals.closure_goal(None)
    assert g.met is None
    assert g.lines() == ["  [-      ] PyBullet fast mode: speed cap < 1 % of control steps, "
                         "closure gap < 5 mm: not measured by make bench: see docs/fidelity.md"]


def test_threads_bound_is_amdahl_over_the_physics_share() -> None:
    from benchmarks.bench_closed_loop import threads_bound

    split = {"physics": 150.0, "robot": 20.0, "agent": 20.0, "loop": 10.0}  # p = 0.75
    assert threads_bound(split, 2) == pytest.approx(1 / (0.25 + 0.75 / 2))
    assert threads_bound(split, 1) == pytest.approx(1.0)


def test_workers_available_reads_the_top_level_key(tmp_path: Path) -> None:
    from benchmarks.bench_closed_loop import workers_available

    conf = tmp_path / "config.yaml"
    conf.write_text("defaults:\n  - run_schema\nbatch_size: 1\nrobot:\n  workers: 2\n")
    assert workers_available(conf) is False
    conf.write_text("batch_size: 1\nworkers: null   # processes\n")
    assert workers_available(conf) is True


def test_scaling_above_the_core_count_is_not_counted_as_met() -> None:
    """2.42x on 2 cores (make bench, 2026-12-25) measures a slowed one-core run: such a row is
    named and left out, and the goal is judged on the others (or not at all)."""
    beyond = _row("mujoco workers=2", 16, 2.42, 1.7)
    g = goals.scaling_goal([beyond, _row("mujoco threads=2", 16, 1.5, 1.46, 1.48)], cores=2)
    assert g.met is False and "B = 16: 1.50x (mujoco threads=2)" in g.measured
    assert "workers=2 at B = 16: 2.42x is more than 2 cores can give" in g.where
    g = goals.scaling_goal([beyond], cores=2)
    assert g.met is None and "2.42x is more than 2 cores" in g.where
    g = goals.scaling_goal([beyond, _row("mujoco workers=2", 64, 1.9, 2.0)], cores=2)
    assert g.met is None  # B = 64 reaches it, B = 16 is not measured
    assert goals.scaling_goal([_row("mujoco workers=2", 16, 2.05, 2.0)], cores=2).met is True


def test_load_names_the_steal_since_the_previous_call(monkeypatch) -> None:
    """The hypervisor's share of the CPU ticks between two calls (a shared host), none when
    /proc/stat is not there."""
    import benchmarks.__main__ as bench

    ticks = iter([(100, 1000), (125, 1100), None])
    monkeypatch.setattr(bench, "_cpu_times", lambda: next(ticks))
    monkeypatch.setattr(bench, "_last_cpu_times", None)
    assert "steal" not in bench.load()
    assert bench.load().endswith(", steal 25 %")
    assert "steal" not in bench.load()


def test_descendants_cpu_counts_a_running_grandchild() -> None:
    """The browser's CPU is read off /proc for every process below this one (Playwright's
    driver starts the browser): a grandchild that burned 0.3 s counts."""
    import subprocess
    import sys

    from benchmarks.bench_live import descendants_cpu

    burn = ("import subprocess, sys; subprocess.run([sys.executable, '-c', "
            "'import time, sys\\nt = time.process_time()\\nwhile time.process_time() - t < 0.3: pass\\n"
            "print(1, flush=True)\\nsys.stdin.readline()'])")
    before = descendants_cpu()
    p = subprocess.Popen([sys.executable, "-c", burn], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == "1"
        during = descendants_cpu()
    finally:
        assert p.stdin is not None
        p.stdin.write("\n")
        p.stdin.close()
        p.wait(timeout=60)
    assert before is not None and during is not None
    assert during - before >= 0.25
