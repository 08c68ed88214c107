"""Benchmark: the closed loop as ``gso-run`` runs it, against the bare physics of the same world.

Per engine, for ARMBAND m = 13 and 40 at B = 1, 16, 64 (``--quick``: m = 13, B = 1 and 16):

- ``bare``: the physics engine's own stepping alone (PyBullet's ``stepSimulation``, MuJoCo's
  ``mj_step``), timed inside the closed-loop run: the same world on the same trajectory, without
  our servo law, reads, agent, metrics or logs;
- ``closed``: robot + batched SeMoX agent + cross-motor teacher + series/metrics + TensorBoard
  logging, i.e. :func:`sims.runner.loop.simulate` with the experiment's settings, writing to a
  temp dir;
- their ratio; rates are simulated seconds of all B robots per wall second, one thread (MuJoCo
  ``threads=1``: the per-core rate).

:func:`mujoco_threads` (``--threads``): MuJoCo ARMBAND m = 13 at B = 16 and 64, the default
integrator and ``implicitfast``, on 1 thread and on every core of the machine: the closed-loop
rate, the rate per core, the scaling, and where a robot-step's time goes (physics = ``mj_step``,
robot = the rest of ``robot.step``, agent = ``agent.step``, loop = metrics, series, logs), with
``os.getloadavg()`` beside it (the machine may be shared).

:func:`one_core_parts` (``make bench``'s section (a)) is :func:`closed_parts` at the code's default
settings, with :func:`settings` (the engine, integrator and physics step it used);
:func:`gso_run_rate` (section (b)) runs ``gso-run`` itself in a subprocess with ``workers=N``
(the batch split over N processes) and reads the loop's wall time from the robots'
``metrics.json``; :func:`threads_bound` is the most N threads can give when only the physics runs
in parallel.

:func:`reproduction_hours` extrapolates the wall time of each paper figure at full size from the
measured closed-loop rates (one process per core). Run:
``python -m benchmarks.bench_closed_loop [--quick] [--seconds S] [--engines pybullet mujoco]
[--threads]``; ``python -m benchmarks`` prints these tables with the goals.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

from gso_torch import GuidedAgent, SeMoX
from gso_torch.teachers import CrossMotorTeacher
from sims.robots import Armband
from sims.robots.engines.mujoco import machine_cores
from sims.runner.loop import RunSpec, simulate

ENGINES = ("pybullet", "mujoco")

#: (figure, ring sizes (None: TWOWHEELED), runs per ring size, duration s), the paper's sizes.
FIGURES: list[tuple[str, list[int] | None, int, float]] = [
    ("fig2 (TWOWHEELED, 6 γ × 5 × 20 min)", None, 6 * 5, 1200.0),
    ("fig4 (8 γ × 5 × 30 min)", [13], 8 * 5, 1800.0),
    ("fig5 (8 γ × 5 × 30 min)", [13], 8 * 5, 1800.0),
    ("fig6a (14 l × 20 × 10 min)", [13], 14 * 20, 600.0),
    ("fig6b (9 m × 20 × 10 min)", [6, 8, 10, 13, 16, 20, 25, 30, 40], 20, 600.0),
]


def _timed_physics(robot: Any) -> list[float]:
    """Shadow the engine's own stepping call with a timed one; returns the accumulators [wall s,
    CPU s, CPU s in the main thread] (with MuJoCo's threads, summed over the threads)."""
    spent = [0.0, 0.0, 0.0]
    lock = threading.Lock()
    main = threading.main_thread()
    be = robot.backend

    def add(wall: float, cpu: float) -> None:
        with lock:
            spent[0] += wall
            spent[1] += cpu
            if threading.current_thread() is main:
                spent[2] += cpu

    if robot.engine == "pybullet":
        step_simulation = be.client.stepSimulation

        def timed() -> None:
            t, c = time.perf_counter(), time.thread_time()
            step_simulation()
            add(time.perf_counter() - t, time.thread_time() - c)

        be.client.stepSimulation = timed
    else:
        mj = be.mujoco

        class _Timed:  # the module with a timed mj_step (the backend reads ``self.mujoco``)
            def __getattr__(self, name: str) -> Any:
                return getattr(mj, name)

            @staticmethod
            def mj_step(model: Any, data: Any, nstep: int = 1) -> None:
                t, c = time.perf_counter(), time.thread_time()
                mj.mj_step(model, data, nstep=nstep)
                add(time.perf_counter() - t, time.thread_time() - c)

        be.mujoco = _Timed()
    return spent


def _timed(obj: Any, name: str) -> list[float]:
    """Shadow ``obj.name`` (a method) with a timed call on the instance; returns the accumulators
    [wall s, CPU s of the calling thread]."""
    spent = [0.0, 0.0]
    call = getattr(obj, name)

    def timed(*args: Any, **kwargs: Any) -> Any:
        t, c = time.perf_counter(), time.thread_time()
        out = call(*args, **kwargs)
        spent[0] += time.perf_counter() - t
        spent[1] += time.thread_time() - c
        return out

    setattr(obj, name, timed)
    return spent


def run_closed(robot: Any, agent: Any, gamma: float, seconds: float) -> tuple[float, float]:
    """(bare, closed) simulated seconds of all robots per wall second of ``simulate``'s loop."""
    parts = closed_parts(robot, agent, gamma, seconds)
    return parts["bare"], parts["closed"]


def closed_parts(robot: Any, agent: Any, gamma: float, seconds: float) -> dict[str, float]:
    """``simulate``'s loop timed by part.

    Returns ``bare`` and ``closed`` (sim-s/s of all robots per wall second, as :func:`run_closed`),
    ``cpu_rate`` (sim-s per CPU second of the process: the per-core rate that waiting for a
    shared core does not lower), and CPU µs per robot-step of ``physics`` (the engine's stepping,
    all threads), ``robot`` (the rest of ``robot.step`` in the calling thread), ``agent`` and
    ``loop`` (all else: metrics, series, logs, the pool's reads), and ``wall`` (s).
    """
    B = robot.batch_size
    spent = _timed_physics(robot)
    in_robot = _timed(robot, "step")
    in_agent = _timed(agent, "step")
    marks: list[float] = []  # process CPU time at the first and after the last robot step
    step = robot.step

    def marked(y: Any) -> Any:
        if not marks:
            marks.append(time.process_time())
        out = step(y)
        marks[1:] = [time.process_time()]
        return out

    robot.step = marked
    with tempfile.TemporaryDirectory() as tmp:
        dirs = [Path(tmp) / f"b{b}" for b in range(B)]
        for d in dirs:
            d.mkdir()
        spec = RunSpec(duration=seconds, seed=1, gammas=[gamma] * B, run_dirs=dirs,
                       checkpoint_dir=Path(tmp), progress=False, figure_every=0.0)
        simulate(robot, agent, getattr(agent, "teacher", None), spec)
        cpu = marks[-1] - marks[0]  # the loop's steps, all threads (setup and teardown left out)
        loop_wall = json.loads((dirs[0] / "metrics.json").read_text())["wall_seconds"]
    robot.close()
    us = 1e6 / (round(seconds / robot.control_dt) * B)  # per robot-step
    rob = max(in_robot[1] - spent[2], 0.0)
    return {
        "bare": seconds * B / spent[0], "closed": seconds * B / loop_wall,
        "cpu_rate": seconds * B / cpu, "physics": spent[1] * us, "robot": rob * us,
        "agent": in_agent[1] * us, "loop": max(cpu - spent[1] - rob - in_agent[1], 0.0) * us,
        "wall": loop_wall,
    }


def _armband_agent(m: int, B: int) -> Any:
    return GuidedAgent(SeMoX(m, m, c_init=0.5, gamma_cont=0.005, gamma_teach=0.003, batch_size=B),
                       CrossMotorTeacher(m, k=1))


def armband_rates(m: int, B: int, seconds: float, engine: str = "pybullet",
                  threads: int | None = 1) -> tuple[float, float]:
    """(bare, closed) of ARMBAND m, B rings under SeMoX + cross-motor coupling (γ 0.003, k 1);
    MuJoCo on ``threads`` threads (1: the per-core rate)."""
    robot = Armband(segments=m, batch_size=B, engine=engine, threads=threads)
    return run_closed(robot, _armband_agent(m, B), 0.003, seconds)


def mujoco_threads(batches: Sequence[int] = (16, 64), seconds: float | None = None,
                   integrators: Sequence[str | None] = (None, "implicitfast"), repeats: int = 1,
                   report: Callable[[str], None] = print) -> dict[tuple[int, str, int], dict[str, float]]:
    """{(B, integrator, threads): :func:`closed_parts`} of MuJoCo ARMBAND m = 13 on 1 thread and
    on every core, each printed as measured, then the scaling per B and integrator."""
    cores = machine_cores()
    rows: dict[tuple[int, str, int], dict[str, float]] = {}
    report(f"{'B':>3s} {'integrator':12s} {'thr':>3s} {'closed sim-s/s':>14s} {'per core':>8s} "
           f"{'per CPU-s':>9s} | CPU µs per robot-step: {'physics':>7s} {'robot':>6s} {'agent':>6s} "
           f"{'loop':>6s} | load")
    for B in batches:
        sec = seconds or default_seconds(13, B)
        for integ in integrators:
            name = integ or "implicit"
            for threads in sorted({1, cores}):
                def once(B: int = B, threads: int = threads, integ: str | None = integ,
                         sec: float = sec) -> dict[str, float]:
                    robot = Armband(segments=13, batch_size=B, engine="mujoco", threads=threads,
                                    integrator=integ)
                    return closed_parts(robot, _armband_agent(13, B), 0.003, sec)

                r = max((once() for _ in range(repeats)), key=lambda p: p["closed"])
                rows[(B, name, threads)] = r
                load = " ".join(f"{x:.1f}" for x in os.getloadavg())
                report(f"{B:3d} {name:12s} {threads:3d} {r['closed']:14.1f} "
                       f"{r['closed'] / threads:8.1f} {r['cpu_rate']:9.1f} | {'':22s} "
                       f"{r['physics']:7.0f} {r['robot']:6.0f} {r['agent']:6.0f} {r['loop']:6.0f} "
                       f"| {load}")
    if cores > 1:
        for B in batches:
            for integ in integrators:
                name = integ or "implicit"
                one = rows[(B, name, 1)]
                up = rows[(B, name, cores)]["closed"] / one["closed"]
                ideal = threads_bound(one, cores)
                report(f"scaling B={B} {name}: {cores} threads {up:.2f}x one thread (wall, measured); "
                       f"{ideal:.2f}x on {cores} free cores if only the physics runs in parallel "
                       f"(from the one-thread CPU split)")
    return rows


def settings(robot: Any) -> str:
    """The engine settings a robot runs with: the engine, its integrator (MuJoCo) and physics
    step, as the code's defaults gave them."""
    integ = getattr(robot.backend, "integrator", None) if robot.engine == "mujoco" else None
    return f"{robot.engine} {integ or '-'} dt={robot.physics.physics_dt:g}"


def one_core_parts(engine: str, B: int, seconds: float, m: int = 13,
                   threads: int = 1) -> tuple[str, dict[str, float]]:
    """(:func:`settings`, :func:`closed_parts`) of ARMBAND m, B rings under SeMoX + cross-motor
    coupling (γ 0.003, k 1) at the code's default settings, MuJoCo on ``threads`` threads."""
    robot = Armband(segments=m, batch_size=B, engine=engine, threads=threads)
    return settings(robot), closed_parts(robot, _armband_agent(m, B), 0.003, seconds)


def workers_available(config: Path | None = None) -> bool:
    """Whether gso-run has the top-level key ``workers`` (conf/config.yaml)."""
    import yaml

    path = config or Path(__file__).resolve().parents[1] / "conf" / "config.yaml"
    return "workers" in (yaml.safe_load(path.read_text()) or {})


def _gso_run_command() -> list[str]:
    exe = Path(sys.executable).with_name("gso-run")
    return [str(exe)] if exe.is_file() else [sys.executable, "-c",
                                             "from sims.runner.cli import main; main()"]


def gso_run_rate(engine: str, B: int, seconds: float, workers: int | None, m: int = 13,
                 threads: int = 1) -> dict[str, float]:
    """``gso-run`` as a user runs it, in a subprocess: ARMBAND m, B rings, SeMoX + cross-motor
    coupling (γ 0.003, k 1), the default settings, ``workers`` processes (None: the key left out,
    for a gso-run without it), MuJoCo on ``threads`` threads per process.

    Returns ``rate`` (sim-s of all robots per wall second of the loop: the longest
    ``wall_seconds`` of the robots' metrics.json, i.e. the slowest worker's loop, start-up left
    out), ``loop_wall``, ``process_wall`` (s, start-up and the end included), ``cpu`` (CPU s of
    the process and its workers) and ``cores_used`` (``cpu`` / ``process_wall``).
    """
    import resource

    with tempfile.TemporaryDirectory(prefix="bench-gso-run-") as tmp:
        run = Path(tmp) / "run"
        cmd = [*_gso_run_command(), "robot=armband", f"robot.engine={engine}",
               f"robot.segments={m}", f"batch_size={B}", f"duration={seconds:g}",
               "guidance.gamma=0.003", f"robot.threads={threads}", "progress=false",
               "figure_every=0", "checkpoint_every=0", f"hydra.run.dir={run}"]
        if workers is not None:
            cmd.append(f"workers={workers}")
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            tail = "\n".join((proc.stderr or proc.stdout).strip().splitlines()[-5:])
            raise RuntimeError(f"gso-run exited {proc.returncode}: {' '.join(cmd)}\n{tail}")
        loop = max(json.loads(p.read_text())["wall_seconds"] for p in run.glob("b*/metrics.json"))
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return {"rate": B * seconds / loop, "loop_wall": loop, "process_wall": wall, "cpu": cpu,
            "cores_used": cpu / wall}


def _bare_physics_worker(mjcf: str, steps: int, ready: Any, start: Any, out: Any) -> None:
    """One process of :func:`machine_ceiling`: ``steps`` ``mj_step`` of the model ``mjcf`` under a
    fixed command, timed from when ``start`` is set (it says ``ready`` once built); the wall
    seconds go to ``out``."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf)
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.5
    mujoco.mj_step(model, data, 200)
    ready.put(True)
    start.wait()
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, steps)
    out.put(time.perf_counter() - t0)


def machine_ceiling(cores: int, steps: int = 150_000, repeats: int = 3) -> dict[str, float]:
    """What ``cores`` cores of this machine give for ``cores`` independent copies of the bare
    physics (one ARMBAND m = 13 ring's ``mj_step`` in C at the default settings,
    one process each, nothing shared, no Python in the loop) against one copy alone: the most any
    split of a run over processes can reach here (a VM's cores may share a physical core or its
    caches). Alone and together are interleaved ``repeats`` times; the best of each.

    Returns ``alone_us`` and ``together_us`` (µs per ``mj_step``, the slowest copy's) and
    ``ratio`` = ``cores`` × alone / together.
    """
    import multiprocessing as mp

    r = Armband(segments=13, engine="mujoco", threads=1)
    mjcf = r.backend.mjcf()  # the model of one robot at the default settings
    r.close()
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")

    def once(n: int) -> float:
        ready, start, out = ctx.Queue(), ctx.Event(), ctx.Queue()
        procs = [ctx.Process(target=_bare_physics_worker, args=(mjcf, steps, ready, start, out))
                 for _ in range(n)]
        for q in procs:
            q.start()
        for _ in procs:  # every copy built before the clock starts
            ready.get(timeout=600)
        start.set()
        walls = [out.get(timeout=600) for _ in procs]
        for q in procs:
            q.join()
        return 1e6 * max(walls) / steps

    alone, together = [], []
    for _ in range(repeats):
        alone.append(once(1))
        together.append(once(cores))
    a, t = min(alone), min(together)
    return {"alone_us": a, "together_us": t, "ratio": cores * a / t}


def threads_bound(one_thread: dict[str, float], threads: int) -> float:
    """The most ``threads`` free cores can give over one thread when only the physics (its share
    of the one-thread run's CPU split) runs in parallel: 1 / (1 − p + p / threads)."""
    total = one_thread["physics"] + one_thread["robot"] + one_thread["agent"] + one_thread["loop"]
    return total / (total - one_thread["physics"] * (1 - 1 / threads))


def twowheeled_rates(B: int, seconds: float, engine: str = "pybullet") -> tuple[float, float]:
    """(bare, closed) of B TWOWHEELED robots under Sox with pairwise teaching (γ 0.01)."""
    from gso_torch import PairwiseTeacher, Sox
    from sims.robots import TwoWheeled

    robot = TwoWheeled(batch_size=B, engine=engine, threads=1)
    agent = GuidedAgent(Sox(2, 2, teaching=True, gamma=0.01, batch_size=B), PairwiseTeacher())
    return run_closed(robot, agent, 0.01, seconds)


def default_seconds(m: int, B: int) -> float:
    """Simulated seconds per measurement: about the same wall time for every case."""
    base = 6.0 if B == 1 else 1.5 if B <= 16 else 0.5
    return base * (13 / m) ** 0.5


def best_of(n: int, f: Callable[[], tuple[float, float]]) -> tuple[float, float]:
    """The best (bare, closed) of ``n`` runs: the one least disturbed by other processes."""
    runs = [f() for _ in range(n)]
    return max(runs, key=lambda r: r[1])


def measure(engines: Sequence[str], sizes: Sequence[int], batches: Sequence[int],
            seconds: float | None = None, repeats: int = 1,
            report: Callable[[str], None] = print) -> dict[tuple[str, Any, int], tuple[float, float]]:
    """{(engine, m or "TW", B): (bare, closed)} for every case, each printed as it is measured."""
    rows: dict[tuple[str, Any, int], tuple[float, float]] = {}
    report(f"{'engine':9s} {'robot':14s} {'B':>3s} {'bare sim-s/s':>13s} {'closed sim-s/s':>15s} "
           f"{'closed/bare':>12s}")
    for eng in engines:
        for m in sizes:
            for B in batches:
                sec = seconds or default_seconds(m, B)
                bare, closed = best_of(repeats, lambda: armband_rates(m, B, sec, eng))  # noqa: B023
                rows[(eng, m, B)] = (bare, closed)
                report(f"{eng:9s} {'ARMBAND m=' + str(m):14s} {B:3d} {bare:13.1f} {closed:15.1f} "
                       f"{closed / bare:12.2f}")
        B_tw = max(batches)
        bare, closed = best_of(repeats, lambda: twowheeled_rates(B_tw, seconds or 2.0, eng))  # noqa: B023
        rows[(eng, "TW", B_tw)] = (bare, closed)
        report(f"{eng:9s} {'TWOWHEELED':14s} {B_tw:3d} {bare:13.1f} {closed:15.1f} "
               f"{closed / bare:12.2f}")
    return rows


def wall_per_sim_second(rows: dict[tuple[str, Any, int], tuple[float, float]], engine: str,
                        m: int, B: int) -> float:
    """Wall seconds per simulated robot-second of ARMBAND m: linear in m between the measured
    sizes (the physics step of the larger rings is in the measured point), ∝ m below them."""
    sizes = sorted(k[1] for k in rows if k[0] == engine and k[2] == B and k[1] != "TW")
    cost = {s: 1.0 / rows[(engine, s, B)][1] for s in sizes}
    if m <= sizes[0] or len(sizes) == 1:
        return cost[sizes[0]] * m / sizes[0]
    lo = max(s for s in sizes if s <= m) if m < sizes[-1] else sizes[-2]
    hi = min(s for s in sizes if s > lo)
    return cost[lo] + (cost[hi] - cost[lo]) * (m - lo) / (hi - lo)


def reproduction_hours(rows: dict[tuple[str, Any, int], tuple[float, float]], engine: str,
                       B: int, cores: int) -> list[tuple[str, float, float]]:
    """[(figure, simulated hours, wall hours)] of the paper's figures at full size with
    ``engine`` at batch size B, one process per core."""
    out = []
    for name, segs, runs, dur in FIGURES:
        if segs is None:
            sim = runs * dur
            wall = sim / rows[(engine, "TW", B)][1]
        else:
            sim = runs * dur * len(segs)
            wall = sum(runs * dur * wall_per_sim_second(rows, engine, m, B) for m in segs)
        out.append((name, sim / 3600, wall / cores / 3600))
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="m = 13 only, B = 1 and 16")
    p.add_argument("--seconds", type=float, default=None, help="simulated seconds per measurement")
    p.add_argument("--engines", nargs="+", default=list(ENGINES), choices=ENGINES)
    p.add_argument("--threads", action="store_true",
                   help="only MuJoCo's thread scaling and integrators (mujoco_threads)")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    if args.threads:
        mujoco_threads([16] if args.quick else [16, 64], args.seconds)
        return
    sizes = [13] if args.quick else [13, 40]
    batches = [1, 16] if args.quick else [1, 16, 64]
    rows = measure(args.engines, sizes, batches, args.seconds)
    for eng in args.engines:
        figs = reproduction_hours(rows, eng, max(batches), 2)
        print(f"\n{eng}: full-size figures, 2 cores, B = {max(batches)}:")
        for name, sim_h, wall_h in figs:
            print(f"  {name:40s} {sim_h:7.1f} sim-h  {wall_h:6.2f} h wall")
        print(f"  {'full reproduction':40s} {sum(f[1] for f in figs):7.1f} sim-h  "
              f"{sum(f[2] for f in figs):6.2f} h wall")


if __name__ == "__main__":
    main()
