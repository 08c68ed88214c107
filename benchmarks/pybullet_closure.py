"""PyBullet's ring in the fast mode: does a closure or engine variant keep it shut (issue 28)?

The fast mode is ARMBAND m = 13, SeMoX + cross-motor coupling, γ_S 0.01, k = 1, run by the
project's own loop (``sims.runner.cli.run``, the config of ``gso-run``) with one variant of the
PyBullet backend patched in for this process only (the defaults in sims/ are untouched). Per
robot it prints:

- the onset (first 10-s mean of v above 0.2 m/s) and the cap share: control steps after the
  onset at which the speed cap scaled the robot's velocities / all control steps after the onset;
- the closure gap after the onset, largest and median: ``RobotState.closure_gap`` (the closing
  hinge's band edges, the TensorBoard tag ``motion/closure_gap``) and the weld's opening (the
  distance between the two halves' centres of plate 0, read from PyBullet);
- the 2nd-half mean v, the blow-up time (first non-finite reading, gap above 0.5 m or speed above
  50 m/s, the loop's fault bounds), and CPU µs per robot per control step (the whole loop, and the
  physics steps alone: ``time.thread_time`` around ``Backend.step``).

Run (one variant per process; ``--list`` names them)::

    python -m benchmarks.pybullet_closure --variant weld_erp_0.8 --seed 211 --batch 2 --duration 200
    python -m benchmarks.pybullet_closure --variant p2p3 --dt 0.0025 --no-cap
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pybullet

from sims.runner.callbacks import RunCallback, RunView

ONSET_SPEED, ONSET_WINDOW = 0.2, 1000  # m/s; control steps (10 s): the onset of docs/fidelity.md
FAST_SPEED = 2.0  # m/s: "rolling fast", the 1-s mean |v| above it
BLOW_GAP, BLOW_SPEED = 0.5, 50.0  # m, m/s: the loop's fault bounds (sims.runner.faults)


# ---------------------------------------------------------------------------- variants
def _engine(**params: Any) -> dict[str, Any]:
    return {"engine": params}


VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    # the weld's own numbers (changeConstraint)
    "weld_erp_0.2": {"weld": {"erp": 0.2}},
    "weld_erp_0.5": {"weld": {"erp": 0.5}},
    "weld_erp_0.8": {"weld": {"erp": 0.8}},
    "weld_erp_0.95": {"weld": {"erp": 0.95}},
    "weld_force_1e4": {"weld": {"maxForce": 1e4}},
    "weld_force_1e8": {"weld": {"maxForce": 1e8}},
    # the engine's numbers (setPhysicsEngineParameter after the project's own)
    "erp_0.8": _engine(erp=0.8, contactERP=0.8, frictionERP=0.8),
    "joint_erp_0.8": _engine(erp=0.8),  # the ERP of the multibody constraints (the weld among them)
    "joint_erp_0.5": _engine(erp=0.5),
    "joint_erp_0.05": _engine(erp=0.05),
    "inner_10": _engine(numNonContactInnerIterations=10),  # extra inner iterations of the weld's rows
    "inner_50": _engine(numNonContactInnerIterations=50),
    "erp_0.05": _engine(erp=0.05, contactERP=0.05, frictionERP=0.05),
    "cfm_1e-4": _engine(globalCFM=1e-4),
    "cfm_1e-6": _engine(globalCFM=1e-6),
    "split_impulse": _engine(useSplitImpulse=1, splitImpulsePenetrationThreshold=-0.01),
    "no_split_impulse": _engine(useSplitImpulse=0),
    "cone_friction": _engine(enableConeFriction=1),
    "substeps_4": _engine(numSubSteps=4),
    # the closure as point-to-point constraints at plate 0's edges instead of the fixed joint
    "p2p3": {"closure": "p2p3"},
    "p2p4": {"closure": "p2p4"},
    # every hinge a constraint
    "maximal": {"maximal": True},
    # the plates' joints damped / given armature-like inertia
    "joint_damping_0.01": {"joint": {"jointDamping": 0.01}},
    "joint_damping_0.05": {"joint": {"jointDamping": 0.05}},
}


def _compose(name: str) -> dict[str, Any]:
    """A variant by name; ``a+b`` combines two."""
    out: dict[str, Any] = {}
    for part in name.split("+"):
        if part not in VARIANTS:
            raise SystemExit(f"--variant: unknown {part!r}; allowed: {', '.join(VARIANTS)} (or a+b)")
        for key, value in VARIANTS[part].items():
            if isinstance(value, dict):
                out.setdefault(key, {}).update(value)
            else:
                out[key] = value
    return out


def patched_backend(variant: dict[str, Any]) -> Any:
    """A subclass of the PyBullet backend applying ``variant`` (see :data:`VARIANTS`)."""
    from sims.robots.description import ArmbandDescription
    from sims.robots.engines import pybullet as pb

    class Probe(pb.Backend):
        physics_seconds = 0.0
        physics_calls = 0

        def build(self) -> None:
            super().build()
            if variant.get("engine"):
                self.client.setPhysicsEngineParameter(**variant["engine"])

        def step(self, targets: np.ndarray | None, n: int) -> None:
            t0 = time.thread_time()
            super().step(targets, n)
            Probe.physics_seconds += time.thread_time() - t0
            Probe.physics_calls += 1

        def _ring(self, b: int) -> int:
            c = self.client
            if variant.get("maximal"):
                real = c.createMultiBody

                def maximal(*args: Any, **kwargs: Any) -> int:
                    return int(real(*args, useMaximalCoordinates=True, **kwargs))

                c.createMultiBody = maximal
                try:
                    body = super()._ring(b)
                except pybullet.error as exc:  # PyBullet 3.2.7 keeps no joints in maximal coordinates
                    raise SystemExit(f"maximal: PyBullet built the ring with {c.getNumJoints(c.getBodyUniqueId(c.getNumBodies() - 1))} "
                                     f"joints ({exc}); its servos cannot act") from None
                finally:
                    del c.createMultiBody
            else:
                body = super()._ring(b)
            weld = c.getConstraintUniqueId(c.getNumConstraints() - 1)
            n = len(self._joints)
            if variant.get("closure"):
                c.removeConstraint(weld)
                weld = -1
                weld = self._points(body, n, variant["closure"])
            elif variant.get("weld"):
                c.changeConstraint(weld, **variant["weld"])
            for j in range(n):
                if variant.get("joint"):
                    c.changeDynamics(body, j, **variant["joint"])
            self.welds = [*getattr(self, "welds", [])[: b], weld]
            return body

        def _points(self, body: int, n: int, kind: str) -> int:
            """Close plate 0's halves by point-to-point constraints at its band edges (and centre)."""
            c = self.client
            assert isinstance(self.description, ArmbandDescription)
            p = self.description.plate
            y = p.width / 2
            # three non-collinear points at least: two would leave plate 0 a hinge
            points = {"p2p3": [(-p.length / 4, -y), (-p.length / 4, y), (p.length / 4, 0.0)],
                      "p2p4": [(-p.length / 4, -y), (-p.length / 4, y), (p.length / 4, -y), (p.length / 4, y)]}[kind]
            last = -1
            for x, yy in points:
                # frames relative to the centres of mass: both halves' sit at plate 0's centre
                last = c.createConstraint(body, n - 1, body, -1, pybullet.JOINT_POINT2POINT, [0.0, 0.0, 0.0],
                                          [x, yy, 0.0], [x, yy, 0.0])
                c.changeConstraint(last, maxForce=1e6)
            return last

        def weld_opening(self) -> np.ndarray:
            """Per robot: the distance between the two halves' centres of plate 0, m."""
            cid = self.client._client
            n = len(self._joints)
            out = []
            for body in self.bodies:
                base = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)[0]
                half = pybullet.getLinkState(body, n - 1, computeForwardKinematics=1, physicsClientId=cid)[0]
                out.append(math.dist(base, half))
            return np.array(out)

    return Probe


# ---------------------------------------------------------------------------- recording
class Record(RunCallback):
    """Per control step and robot: v, cap hits, closure gap, weld opening."""

    def __init__(self, steps: int, batch: int) -> None:
        self.v = np.full((steps, batch), np.nan)
        self.capped = np.zeros((steps, batch), dtype=bool)
        self.gap = np.full((steps, batch), np.nan)
        self.weld = np.full((steps, batch), np.nan)
        self._hits = np.zeros(batch, dtype=np.int64)
        self.n = 0

    def on_step(self, run: RunView) -> None:
        i = run.step - 1
        if i < 0 or i >= len(self.v):
            return
        robot: Any = run.robot
        hits = np.asarray(robot.speed_cap_hits)
        self.capped[i] = hits > self._hits
        self._hits = hits.copy()
        self.v[i] = run.v
        if run.state is not None:
            self.gap[i] = run.state.closure_gap
        self.weld[i] = robot.backend.weld_opening()
        self.n = i + 1


def summarise(rec: Record, b: int, dt: float) -> dict[str, Any]:
    """The measures of robot ``b`` (see the module's docstring)."""
    n = rec.n
    v, gap, weld, capped = rec.v[:n, b], rec.gap[:n, b], rec.weld[:n, b], rec.capped[:n, b]
    bad = ~np.isfinite(v) | ~np.isfinite(gap) | (gap > BLOW_GAP) | (np.abs(v) > BLOW_SPEED)
    blow = int(np.argmax(bad)) if bad.any() else None
    end = blow if blow is not None else n
    csum = np.concatenate([[0.0], np.cumsum(np.nan_to_num(v[:end]))])
    means = (csum[ONSET_WINDOW:] - csum[:-ONSET_WINDOW]) / ONSET_WINDOW
    above = np.flatnonzero(means > ONSET_SPEED)
    onset = int(above[0]) + ONSET_WINDOW if above.size else None
    out: dict[str, Any] = {"onset_s": None if onset is None else onset * dt,
                           "blowup_s": None if blow is None else blow * dt,
                           "v_2nd_half": float(np.nanmean(v[n // 2:end])) if end > n // 2 else None}
    if onset is not None and onset < end:
        sl = slice(onset, end)
        # rolling fast: the 1-s mean speed above FAST_SPEED (a still stretch after the onset left out)
        kernel = np.ones(100) / 100
        fast = np.convolve(np.abs(np.nan_to_num(v[:end])), kernel, mode="same") > FAST_SPEED
        fast[:onset] = False
        out |= {"fast_share": float(fast[sl].mean()),
                "cap_share_fast": float(capped[:end][fast].mean()) if fast.any() else None,
                "gap_p99_fast_mm": 1e3 * float(np.nanpercentile(gap[:end][fast], 99)) if fast.any() else None}
        out |= {"cap_share": float(capped[sl].mean()),
                "gap_max_mm": 1e3 * float(np.nanmax(gap[sl])), "gap_median_mm": 1e3 * float(np.nanmedian(gap[sl])),
                "weld_max_mm": 1e3 * float(np.nanmax(weld[sl])),
                "weld_median_mm": 1e3 * float(np.nanmedian(weld[sl]))}
    out["gap_before_onset_max_mm"] = 1e3 * float(np.nanmax(gap[: onset or end] if (onset or end) else [np.nan]))
    return out


def probe(variant_name: str, seed: int, batch: int, duration: float, dt: float | None,
          cap: bool, out_dir: Path, extra: list[str], npz: Path | None = None) -> list[dict[str, Any]]:
    """Run one variant and return one summary per robot."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from _live_run import compose_run  # type: ignore[import-not-found]  # gso-run's config, composed

    from sims.robots.engines import pybullet as pb
    from sims.runner import cli

    backend = patched_backend(_compose(variant_name))
    real = pb.Backend
    pb.Backend = backend  # type: ignore[misc]  # backend_class reads the module's attribute
    overrides = ["robot.engine=pybullet", "robot.segments=13", "controller=semox", "teacher=cross_motor",
                 "teacher.k=1", "guidance.gamma=0.01", f"duration={duration}", f"seed={seed}",
                 f"batch_size={batch}", "checkpoint_every=0", "log_every=100",
                 *([f"robot.physics_dt={dt}"] if dt else []), *([] if cap else ["robot.speed_cap=null"]), *extra]
    cfg = compose_run(*overrides)
    steps = int(round(duration / 0.01))
    rec = Record(steps, batch)
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        cli.run(cfg, out_dir, callbacks=[rec])
    finally:
        pb.Backend = real  # type: ignore[misc]
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    robot_steps = max(rec.n, 1) * batch
    rows = []
    for b in range(batch):
        metrics = (out_dir if batch == 1 else out_dir / f"b{b}") / "metrics.json"
        status = json.loads(metrics.read_text()).get("status", "?") if metrics.exists() else "?"
        summary = summarise(rec, b, 0.01)
        found = re.search(r"at t=([0-9.]+)s", status)
        if summary["blowup_s"] is None and found:  # stopped by the loop's fault checks (sims.runner.faults)
            summary["blowup_s"] = float(found.group(1))
        row = {"variant": variant_name, "seed": seed + b, "dt": dt, "cap": cap, **summary, "status": status,
               "us_per_robot_step": 1e6 * cpu / robot_steps,
               "physics_us_per_robot_step": 1e6 * backend.physics_seconds / robot_steps,
               "wall_s": wall, "steps": rec.n}
        rows.append(row)
    save = npz or out_dir / "probe.npz"
    save.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(save, v=rec.v[:rec.n], capped=rec.capped[:rec.n],
                        gap=rec.gap[:rec.n], weld=rec.weld[:rec.n])
    return rows


def _fmt(x: Any, spec: str) -> str:
    return "—" if x is None else format(x, spec)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variant", default="default", help="a name of VARIANTS, or a+b")
    ap.add_argument("--seed", type=int, default=211)
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--dt", type=float, default=None, help="physics step, s (default: the engine's)")
    ap.add_argument("--no-cap", action="store_true", help="speed cap off")
    ap.add_argument("--out", type=Path, default=None, help="run directory (default: a temporary one)")
    ap.add_argument("--json", type=Path, default=None, help="append the rows to this JSON-lines file")
    ap.add_argument("--list", action="store_true", help="print the variants and exit")
    ap.add_argument("override", nargs="*", help="further gso-run overrides")
    a = ap.parse_args(argv)
    if a.list:
        for name, spec in VARIANTS.items():
            print(f"{name}: {spec}")
        return
    _compose(a.variant)  # unknown names fail before anything runs
    with tempfile.TemporaryDirectory() as tmp:
        out = a.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        npz = Path("outputs/pybullet_closure") / (
            f"{a.variant}_s{a.seed}_b{a.batch}_dt{a.dt or 'default'}_{'nocap' if a.no_cap else 'cap'}_{a.duration:g}s.npz")
        rows = probe(a.variant, a.seed, a.batch, a.duration, a.dt, not a.no_cap, out, a.override, npz)
    print("| variant | seed | dt | cap | onset s | cap share | gap max / median mm | weld max / median mm "
          "| fast share | cap share fast | gap p99 fast mm | 2nd-half v | blow-up s | µs/robot-step (physics) |")
    print("|---" * 14 + "|")
    for r in rows:
        print(f"| {r['variant']} | {r['seed']} | {r['dt'] or 'default'} | {'on' if r['cap'] else 'off'} "
              f"| {_fmt(r['onset_s'], '.0f')} | {_fmt(r.get('cap_share'), '.1%')} "
              f"| {_fmt(r.get('gap_max_mm'), '.1f')} / {_fmt(r.get('gap_median_mm'), '.1f')} "
              f"| {_fmt(r.get('weld_max_mm'), '.1f')} / {_fmt(r.get('weld_median_mm'), '.1f')} "
              f"| {_fmt(r.get('fast_share'), '.0%')} | {_fmt(r.get('cap_share_fast'), '.1%')} "
              f"| {_fmt(r.get('gap_p99_fast_mm'), '.1f')} "
              f"| {_fmt(r['v_2nd_half'], '.2f')} | {_fmt(r['blowup_s'], '.0f')} "
              f"| {r['us_per_robot_step']:.0f} ({r['physics_us_per_robot_step']:.0f}) |")
    if a.json:
        with a.json.open("a") as fh:
            for r in rows:
                fh.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
