"""A larger MuJoCo step for ARMBAND m = 13: stability under random commands and open-loop gait speeds.

Each variant (physics step, integrator, hinge armature, weld solref; armature and solref set on
the compiled model) runs S simulated seconds of random commands (a new uniform command every
10 ms; failed: closure gap > 0.05 m, non-finite state or flight), then the open-loop travelling
wave at 0.25 Hz (D = +1) and 0.5 Hz (D = -1), mean speed over 20-40 s, and the bare physics rate.
Speeds are given against the first variant named. docs/performance.md, "A larger MuJoCo step".

Run: ``python -m benchmarks.mujoco_step SECONDS [VARIANT ...]`` (variants: the keys of ``V``).

``python -m benchmarks.mujoco_step rollout [B] [STEPS]``: the batch's stepping on the backend's
thread pool against ``mujoco.rollout`` on as many threads (ARMBAND m = 13, random commands, the
same reads after each control step), µs per robot-step, with the load average (docs/mujoco.md,
"Every core in one run").
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any

import numpy as np

from sims.robots import Armband

#: name -> physics_dt, integrator, hinge armature (kg m^2), weld solref
V: dict[str, dict[str, Any]] = {
    "dt0.00125 implicit (default)": dict(dt=0.00125),
    "dt0.00125 implicitfast": dict(dt=0.00125, integ="implicitfast"),
    "dt0.005 implicit": dict(dt=0.005),
    "dt0.01 implicit": dict(dt=0.01),
    "dt0.01 implicitfast": dict(dt=0.01, integ="implicitfast"),
    "dt0.01 armature 0.002": dict(dt=0.01, arm=0.002),
    "dt0.01 armature 0.01": dict(dt=0.01, arm=0.01),
    "dt0.01 weld solref 0.04": dict(dt=0.01, weld=(0.04, 1.0)),
    "dt0.01 armature 0.01 + weld 0.04": dict(dt=0.01, arm=0.01, weld=(0.04, 1.0)),
    "dt0.01 armature 0.01 implicitfast": dict(dt=0.01, arm=0.01, integ="implicitfast"),
}


def make(v: dict[str, Any]) -> Armband:
    r = Armband(segments=13, engine="mujoco", physics_dt=v["dt"], integrator=v.get("integ"))
    model = r.backend.model
    if v.get("arm"):
        model.dof_armature[r.backend._vadr.reshape(-1)] = v["arm"]
    if v.get("weld"):
        model.eq_solref[:] = v["weld"]
    return r


def wave(m: int, t: int, f: float, d: int) -> np.ndarray:
    i = np.arange(m)
    return np.sin(2 * math.pi * f * t * 0.01 - 4 * math.pi * i * d / m)


def speed(v: dict[str, Any], f: float, d: int, t0: float = 20.0, t1: float = 40.0) -> float:
    r = make(v)
    r.reset(seed=0)
    vs = []
    for t in range(int(t1 / 0.01)):
        r.step(wave(13, t, f, d)[None])
        if t * 0.01 >= t0 and t % 10 == 0:
            vs.append(r.state().v[0])
    r.close()
    return float(np.mean(vs))


def chatter(v: dict[str, Any], seconds: float) -> tuple[float, float, float]:
    """(seconds held, worst closure gap, wall seconds)."""
    r = make(v)
    r.reset(seed=3)
    rng = np.random.default_rng(0)
    worst = 0.0
    top = max(2.0, r.description.circumradius + 0.5)
    t0 = time.perf_counter()
    for t in range(int(seconds / 0.01)):
        try:
            r.step(rng.uniform(-1.0, 1.0, (1, 13)))
        except (ValueError, RuntimeError):
            return t * 0.01, worst, time.perf_counter() - t0
        if t % 10 == 0:
            s = r.state()
            worst = max(worst, float(s.closure_gap[0]))
            if not (np.all(np.isfinite(s.com)) and s.com[0, 2] < top and worst < 0.05):
                r.close()
                return t * 0.01, worst, time.perf_counter() - t0
    r.close()
    return seconds, worst, time.perf_counter() - t0


def bare(v: dict[str, Any], seconds: float = 20.0) -> float:
    r = make(v)
    r.reset(seed=0)
    r.step(np.zeros((1, 13)))
    t0 = time.perf_counter()
    for _ in range(int(seconds / 0.01)):
        r.bare_step()
    wall = time.perf_counter() - t0
    r.close()
    return seconds / wall


def pool_vs_rollout(B: int = 16, steps: int = 200, threads: int = 2) -> tuple[float, float]:
    """µs per robot-step of the backend's pool and of ``mujoco.rollout`` (``threads`` each).

    ``rollout`` takes the state in and hands it out at every call (a control step: 8 physics
    steps with one command); its data are per thread, so each robot's state is set back into its
    own data for the reads, which the pool does in place. ``rollout`` here starts every call
    without the solver's warm start, so its trajectory is not the pool's either.
    """
    import mujoco
    from mujoco import rollout

    ys = np.random.default_rng(0).uniform(-1, 1, (steps, B, 13))
    r = Armband(segments=13, batch_size=B, engine="mujoco", threads=threads, speed_cap=None)
    be, n = r.backend, r.physics.substeps
    r.reset(seed=0)
    t0 = time.perf_counter()
    for y in ys:
        be.step(r.targets(y), n)
        be.links()
    pool = time.perf_counter() - t0
    r.reset(seed=0)
    model, datas = be.model, be.datas
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty((B, mujoco.mj_stateSize(model, spec)))
    for b, d in enumerate(datas):
        mujoco.mj_getState(model, d, state[b], spec)
    out = np.empty((B, n, state.shape[1]))
    with rollout.Rollout(nthread=threads) as ro:
        t0 = time.perf_counter()
        for y in ys:
            ctrl = np.repeat(r.targets(y)[:, None, :], n, axis=1)
            ro.rollout([model] * B, datas[:threads], state, ctrl, nstep=n, skip_checks=True,
                       state=out, control_spec=mujoco.mjtState.mjSTATE_CTRL.value)
            state = np.ascontiguousarray(out[:, -1])
            for b in range(B):
                mujoco.mj_setState(model, datas[b], state[b], spec)
                be._sync(b)
            be._links_now = None
            be.links()
        roll = time.perf_counter() - t0
    r.close()
    return 1e6 * pool / (steps * B), 1e6 * roll / (steps * B)


def main(argv: list[str]) -> None:
    if argv and argv[0] == "rollout":
        B = int(argv[1]) if len(argv) > 1 else 16
        steps = int(argv[2]) if len(argv) > 2 else 200
        for _ in range(2):  # the second pair: both warm
            pool, roll = pool_vs_rollout(B, steps)
        print(f"B={B}, 2 threads: pool {pool:.0f} µs per robot-step, rollout {roll:.0f} "
              f"(load {' '.join(f'{x:.1f}' for x in os.getloadavg())})")
        return
    secs = float(argv[0]) if argv else 600.0
    ref: dict[tuple[float, int], float] | None = None
    for name in argv[1:] or list(V):
        v = V[name]
        held, gap, wall = chatter(v, secs)
        sp = {fd: speed(v, *fd) for fd in [(0.25, 1), (0.5, -1)]}
        ref = ref or sp
        rel = " ".join(f"{f}Hz D{d:+d}: {s:+.3f} m/s ({100 * (s / ref[(f, d)] - 1):+.1f}%)"
                       for (f, d), s in sp.items())
        print(f"{name:36s} chatter held {held:6.1f}/{secs:.0f} s (gap max {gap:.4f} m, "
              f"{wall:.0f} s wall) | {rel} | bare {bare(v):.0f} sim-s/s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
