"""``experiment=demonstration``: teaching by demonstration, end to end (docs/demonstration.md).

The paper (Discussion): "A certain behavior is demonstrated by a human operator by passively
moving the robot. In the case of the ARMBAND robot, one can easily imagine that the robot is
pushed along the ground such that a locomotion pattern is formed. Based on the sensor readings,
the correlations between the sensor channels can be determined and serve as a basis for the
construction of a specific cross-sensor teaching configuration."

Phase 1 (:func:`demonstrate`): the ring is rolled passively by an external torque about its
axis (``demonstration.direction`` · ``demonstration.torque``, the operator's hand), the servos
holding their rest targets (``servos=holding``, y = 0) or following the measured angles
(``servos=following``: compliant, they only damp); its sensors are recorded and saved in
``demonstration.npz``. A teaching configuration π is derived from them
(:func:`gso_torch.demonstration.derive_coupling`). Phase 2: a fresh homeokinetic controller
runs under that teacher and guidance, through the ordinary :func:`~sims.runner.loop.simulate`;
``metrics.json`` gets ``mean_v_guided`` and the ``demonstration`` block.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from hydra.errors import CompactHydraException
from omegaconf import DictConfig, OmegaConf

from gso_torch import GuidedAgent
from gso_torch.demonstration import DemonstrationError, DerivedCoupling, derive_coupling
from gso_torch.teachers import (
    CrossMotorTeacher,
    CrossSensorTeacher,
    Teacher,
    cross_motor_permutation,
)
from sims.robots.base import BatchedRobot
from sims.robots.geometry import quat_to_mats

from . import checkpoint as _ck
from .assemble import build, run_configs, run_spec
from .loop import simulate
from .recorder import Recorder, write_json, write_npz

__all__ = ["demonstrate", "rolling_torques", "run_demonstration", "DemonstrationFailed",
           "SERVO_MODES", "TEACH_SPACES", "DEMONSTRATION_FILE"]

log = logging.getLogger(__name__)

#: Phase 1's servos: ``"holding"`` (targets at rest, y = 0) or ``"following"`` (targets = the
#: measured angles: compliant, the servos only damp).
SERVO_MODES = ("holding", "following")
#: Phase 2's teacher: ``"sensor"`` (cross-sensor teaching, the paper's proposal) or ``"motor"``
#: (the same π as a cross-motor coupling).
TEACH_SPACES = ("sensor", "motor")
#: The file phase 1 writes into the run directory.
DEMONSTRATION_FILE = "demonstration.npz"


class DemonstrationFailed(CompactHydraException):
    """Nothing could be derived from the demonstration (one line; its data are kept)."""


def rolling_torques(robot: BatchedRobot, torque: np.ndarray) -> np.ndarray:
    """World torques [B, L, 3] that roll each ring about its own axis: ``torque[b]`` N·m in
    all, shared equally by the L plates; ``torque > 0`` rolls forward (``state().v > 0``)."""
    st = robot.state()
    poses = st.link_poses
    axis = quat_to_mats(poses[:, :, 3:7])[:, :, :, 1].mean(axis=1)  # the ring axis, [B, 3]
    sign = float(getattr(robot.description, "roll_sign", 1))
    fwd = sign * np.stack([axis[:, 1], -axis[:, 0], np.zeros(len(axis))], axis=1)
    fwd /= np.maximum(np.linalg.norm(fwd, axis=1, keepdims=True), 1e-12)
    about = np.cross(np.array([0.0, 0.0, 1.0]), fwd)  # ω along ẑ × forward rolls forward
    L = poses.shape[1]
    per_link = (np.asarray(torque, dtype=np.float64)[:, None] * about) / L
    return np.repeat(per_link[:, None, :], L, axis=1)


def demonstrate(robot: BatchedRobot, *, direction: int, duration: float, torque: float,
                servos: str, seed: int) -> dict[str, np.ndarray]:
    """Phase 1: roll the ring passively and record what its sensors read.

    Args:
        robot: The ring(s) (an ARMBAND :class:`~sims.robots.base.BatchedRobot`).
        direction: +1 forward, −1 backward.
        duration: Simulated seconds.
        torque: The push, N·m about the ring axis (all plates together).
        servos: One of :data:`SERVO_MODES`.
        seed: The robot's reset seed.

    Returns:
        ``t`` [T], ``x`` [T, B, n] (the sensors the controller would read), ``y`` [T, B, m] (the
        servo commands), ``v`` [T, B], ``com_xy`` [T, B, 2], ``torque`` [T, B].
    """
    if direction not in (-1, 1):
        raise ValueError(f"demonstration.direction must be 1 or -1, got {direction!r}")
    if servos not in SERVO_MODES:
        raise ValueError(f"demonstration.servos must be one of {SERVO_MODES}, got {servos!r}")
    dt = float(robot.control_dt)
    T = max(1, int(round(duration / dt)))
    B, n, m = robot.batch_size, robot.n_sensors, robot.n_motors
    out = {"x": np.zeros((T, B, n)), "y": np.zeros((T, B, m)), "v": np.zeros((T, B)),
           "com_xy": np.zeros((T, B, 2)), "torque": np.full((T, B), direction * torque)}
    robot.reset(seed=seed)
    push = np.full(B, direction * float(torque))
    y = np.zeros((B, m))
    for t in range(T):
        robot.apply_external(rolling_torques(robot, push))
        if servos == "following":
            y = robot.sensors()[:, :m]
        x = robot.step(torch.from_numpy(y))
        st = robot.state()
        out["x"][t], out["y"][t], out["v"][t], out["com_xy"][t] = x.numpy(), y, st.v, st.com[:, :2]
    robot.apply_external(None)
    out["t"] = np.arange(1, T + 1) * dt
    return out


def _teacher(coupling: DerivedCoupling, space: str, threshold: float) -> Teacher:
    if space == "sensor":
        return CrossSensorTeacher(coupling.perm, threshold=threshold)
    return CrossMotorTeacher(len(coupling.perm), perm=coupling.perm, threshold=threshold)


def _k_of(perm: list[int]) -> int | None:
    """The k whose cross-motor permutation (paper Eqs. 12–13) π is, or None."""
    for k in (-1, 0, 1):
        if cross_motor_permutation(len(perm), k) == perm:
            return k
    return None


def _log_phase1(run_dir: Path, demo: dict[str, np.ndarray], coupling: DerivedCoupling | None,
                dt: float, every: int) -> None:
    """Phase 1 in TensorBoard (tags ``demonstration/*``, steps of phase 1), with the heat maps
    of the correlations and of the chosen π."""
    rec = Recorder(run_dir / "tb", step_seconds=dt)
    T = demo["v"].shape[0]
    for a in range(0, T, every):
        b = min(a + every, T)
        rec.record("demonstration/velocity", float(demo["v"][a:b, 0].mean()))
        rec.record("demonstration/torque", float(demo["torque"][a:b, 0].mean()))
        rec.record("demonstration/sensor_std", float(demo["x"][:b, 0].std(0).mean()))
        rec.dump(b)
    if coupling is not None:
        rec.heatmap("demonstration/lagged_correlation", coupling.corr, T,
                    title=f"corr(x_i(t), x_j(t-{coupling.lag}))")
        P = np.zeros_like(coupling.corr)
        P[np.arange(len(coupling.perm)), coupling.perm] = 1.0
        rec.heatmap("demonstration/chosen_pi", P, T, title=f"chosen pi (shift {coupling.shift})")
    rec.close()


def run_demonstration(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Phase 1, the derivation, phase 2 (``experiment=demonstration``); returns metrics.json.

    Raises:
        DemonstrationFailed: Too little motion to derive a coupling (one line; phase 1's data
            are kept in ``demonstration.npz``).
    """
    run_dir = Path(run_dir)
    d = cfg.demonstration
    if int(cfg.batch_size) != 1:
        raise ValueError(f"experiment=demonstration runs one robot: batch_size must be 1, got {cfg.batch_size}")
    if d.teach_space not in TEACH_SPACES:
        raise ValueError(f"demonstration.teach_space must be one of {TEACH_SPACES}, got {d.teach_space!r}")
    _ck.check_output_dir(run_dir, float(cfg.faults.min_free_mb))
    run_dir.mkdir(parents=True, exist_ok=True)
    robot, agent, _ = build(cfg)
    try:
        if not isinstance(robot, BatchedRobot) or not (hasattr(robot.description, "segments")
                                                       or hasattr(robot.description, "motors")):
            raise ValueError("experiment=demonstration needs robot=armband (a ring to roll) or "
                             "robot=model (a model-file robot to push)")
        demo = demonstrate(robot, direction=int(d.direction), duration=float(d.duration),
                           torque=float(d.torque), servos=str(d.servos), seed=int(cfg.seed))
        dt = float(robot.control_dt)
        write_npz(run_dir / DEMONSTRATION_FILE, {k: np.asarray(v) for k, v in demo.items()})
        try:
            coupling = derive_coupling(demo["x"][:, 0], int(d.lag), estimator=str(d.estimator),
                                       min_activity=float(d.min_activity))
        except DemonstrationError as e:
            _log_phase1(run_dir, demo, None, dt, int(cfg.log_every))
            raise DemonstrationFailed(
                f"gso-run: demonstration: {e}; its data are kept in {run_dir / DEMONSTRATION_FILE}"
            ) from None
        _log_phase1(run_dir, demo, coupling, dt, int(cfg.log_every))
        with np.load(run_dir / DEMONSTRATION_FILE) as z:
            arrays = dict(z)
        arrays.update(corr=coupling.corr, perm=np.asarray(coupling.perm))
        write_npz(run_dir / DEMONSTRATION_FILE, arrays)
        teacher = _teacher(coupling, str(d.teach_space), float(d.threshold))
        guided = GuidedAgent(cast(GuidedAgent, agent).agent, teacher,
                             gamma_schedule=cast(GuidedAgent, agent).gamma_schedule)  # the agent is fresh: no step yet
        run_cfgs = run_configs(cfg, 1)
        (run_dir / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(run_cfgs[0])))
        spec = run_spec(cfg, run_cfgs, [run_dir], checkpoint_dir=run_dir)
        simulate(robot, guided, teacher, spec)
    finally:
        robot.close()
    metrics = json.loads((run_dir / "metrics.json").read_text())
    v_demo = demo["v"][:, 0]
    metrics["mean_v_guided"] = metrics["mean_v"]
    metrics["demonstration"] = {
        "direction": int(d.direction), "duration": float(d.duration), "torque": float(d.torque),
        "servos": str(d.servos), "mean_v": float(v_demo.mean()),
        "lag_steps": coupling.lag, "estimator": coupling.estimator, "perm": coupling.perm,
        "shift": coupling.shift, "k_equivalent": _k_of(coupling.perm),
        "activity": coupling.activity, "teach_space": str(d.teach_space),
        "file": DEMONSTRATION_FILE,
    }
    write_json(run_dir / "metrics.json", metrics)
    log.info("demonstration: pi shift %s (k %s), guided <v> %.3f m/s", coupling.shift,
             _k_of(coupling.perm), metrics["mean_v_guided"])
    return metrics
