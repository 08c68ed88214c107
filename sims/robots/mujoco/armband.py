"""ARMBAND in MuJoCo: the same ring of m hinged plates, generated as MJCF from the description.

Build (conventions of :mod:`sims.robots.description`): plate 0 is split across the ring into two
halves. Its +x half is the root body (free joint; its frame is plate 0's centre), plates 1 … m−1
follow as a chain of hinges, and plate 0's −x half hangs on the last hinge (joint m − 1). A
``weld`` equality constraint joins the two halves, which closes the ring; every one of the m joints
is then a real hinge with its own servo. The two halves together have plate 0's mass and inertia.

Servos are MuJoCo ``position`` actuators: ``τ = clip(kp (θ* − θ) − kp·kd θ̇, ±max_torque)``, which is
the :class:`~sims.robots.description.ServoSpec` law term for term (``kv = kp · kd``, ``forcerange``
= ±max_torque, all already m-scaled by the description). The target θ* is written once per 10 ms
control step; MuJoCo runs the physics substeps (``nstep``). Hard stops are joint ranges at
``stop_factor · [θmin, θmax]`` (MuJoCo's limit constraint). See docs/mujoco.md for the integrator,
solver and contact settings and the cross-engine calibration.
"""

from __future__ import annotations

import math

import numpy as np

from ..base import RobotState, check_float, check_int, check_physics_dt, check_wiring
from ..description import ArmbandDescription, PhysicsSpec, armband_description
from .base import (
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    MujocoBatchedRobot,
    quat_wxyz_to_xyzw,
)

__all__ = [
    "MujocoArmband",
    "armband_mjcf",
    "auto_physics_dt",
    "INTEGRATORS",
    "STIFFNESS_STEP_LIMIT",
]

#: Integrators accepted by ``integrator=``.
INTEGRATORS = ("implicit", "implicitfast", "RK4", "Euler")

#: Largest ``kp · physics_dt²`` (N·m·s²/rad) of the default step (docs/mujoco.md). The reference
#: ring (kp 5) at 0.01 s (5e-4) broke up after 27–36 s of random commands; at 0.005 s (1.25e-4) it
#: held 10 minutes (gap 0.009 m). The m = 40 ring (kp 27) exploded at 0.01 s, left the weld
#: 0.07–0.12 m open at 0.005 s (6.7e-4) and held at 0.0025 s (1.7e-4).
STIFFNESS_STEP_LIMIT = 1.75e-4


def auto_physics_dt(description: ArmbandDescription) -> float:
    """The largest step 0.01 / 2^k (s) with ``kp · dt² ≤ STIFFNESS_STEP_LIMIT``.

    0.005 s (2 substeps per control step) up to m = 15, 0.0025 s up to m = 40 (kp 26.9).
    """
    dt = 0.01
    while description.servo_spec.kp * dt * dt > STIFFNESS_STEP_LIMIT * (1 + 1e-9) and dt > 1e-4:
        dt /= 2.0
    return dt


def _f(x: float) -> str:
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def world_header(
    physics: PhysicsSpec,
    integrator: str,
    *,
    name: str,
    extra_option: str = "",
) -> str:
    """The ``<mujoco>`` opening: compiler, options, visual defaults and the ground plane."""
    return (
        f'<mujoco model="{name}">\n'
        '  <compiler angle="radian" inertiafromgeom="auto" autolimits="true"/>\n'
        f'  <option timestep="{_f(physics.physics_dt)}" integrator="{integrator}" '
        f'iterations="{physics.solver_iterations}" gravity="0 0 {_f(-physics.gravity)}" '
        f"{extra_option}/>\n"
        '  <visual><global offwidth="640" offheight="480"/></visual>\n'
        "  <asset>\n"
        '    <texture name="grid" type="2d" builtin="checker" width="256" height="256" '
        'rgb1="0.45 0.47 0.5" rgb2="0.6 0.62 0.65"/>\n'
        '    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true"/>\n'
        "  </asset>\n"
    )


def ground_xml(friction: float = 1.0) -> str:
    """The ground plane (world collision bits; friction 1: the robot's geoms decide)."""
    return (
        '    <light pos="0 0 8" dir="0 0 -1" directional="true"/>\n'
        f'    <geom name="ground" type="plane" size="0 0 1" material="grid" '
        f'friction="{_f(friction)} 0.005 0.0001" '
        f'contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}"/>\n'
    )


def armband_mjcf(
    description: ArmbandDescription,
    lanes_y: list[float],
    *,
    integrator: str = "implicit",
    weld_solref: tuple[float, float] | None = None,
    weld_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001),
    contact_solref: tuple[float, float] = (0.02, 1.0),
) -> str:
    """MJCF text of B ARMBAND rings (robot b centred at y = ``lanes_y[b]``) on a ground plane.

    Args:
        description: The ring (geometry, masses, servo, physics).
        lanes_y: World y of each ring's centre plane.
        integrator: MuJoCo integrator.
        weld_solref: ``solref`` of the closing weld (None: timeconst 2 · physics_dt, the stiffest
            MuJoCo integrates stably, damping ratio 1).
        weld_solimp: ``solimp`` of the closing weld.
        contact_solref: ``solref`` of the plate contacts (timeconst, dampratio).

    Returns:
        The MJCF document.
    """
    d = description
    m = d.segments
    p = d.plate
    if weld_solref is None:
        weld_solref = (2.0 * d.physics.physics_dt, 1.0)
    sv = d.servo_spec
    alpha = 2.0 * math.pi / m
    step_quat = _vec(math.cos(alpha / 2), 0.0, -math.sin(alpha / 2), 0.0)  # rot_y(−2π/m), wxyz
    half_seg = d.segment_length / 2
    mu = d.physics.ground_friction
    geom_common = (
        f'friction="{_f(mu)} 0.005 0.0001" priority="1" '
        f'contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}" '
        f'solref="{_vec(*contact_solref)}"'
    )
    full = _vec(p.length / 2, p.width / 2, p.thickness / 2)
    half = _vec(p.length / 4, p.width / 2, p.thickness / 2)
    joint_common = f'type="hinge" axis="0 -1 0" range="{_vec(sv.stop_low, sv.stop_high)}"'
    parts = [world_header(d.physics, integrator, name=f"armband{m}"), "  <worldbody>\n"]
    parts.append(ground_xml())
    for b, y0 in enumerate(lanes_y):
        r = f"r{b}_"
        z0 = p.thickness / 2 + 1e-3
        parts.append(f'    <body name="{r}p0" pos="{_vec(0.0, y0, z0)}">\n')
        parts.append(f'      <freejoint name="{r}root"/>\n')
        parts.append(
            f'      <geom name="{r}g0" type="box" size="{half}" pos="{_vec(p.length / 4, 0, 0)}" '
            f'mass="{_f(p.mass / 2)}" rgba="0.2 0.4 0.85 1" {geom_common}/>\n'
        )
        depth = 1
        for n in range(1, m):
            pos = half_seg if n == 1 else d.segment_length
            parts.append(
                f'{"  " * (depth + 2)}<body name="{r}p{n}" pos="{_vec(pos, 0, 0)}" '
                f'quat="{step_quat}">\n'
                f'{"  " * (depth + 3)}<joint name="{r}j{n - 1}" {joint_common}/>\n'
                f'{"  " * (depth + 3)}<geom name="{r}g{n}" type="box" size="{full}" '
                f'pos="{_vec(half_seg, 0, 0)}" mass="{_f(p.mass)}" rgba="0.85 0.45 0.15 1" '
                f"{geom_common}/>\n"
            )
            depth += 1
        parts.append(
            f'{"  " * (depth + 2)}<body name="{r}p0a" pos="{_vec(d.segment_length, 0, 0)}" '
            f'quat="{step_quat}">\n'
            f'{"  " * (depth + 3)}<joint name="{r}j{m - 1}" {joint_common}/>\n'
            f'{"  " * (depth + 3)}<geom name="{r}g0a" type="box" size="{half}" '
            f'pos="{_vec(half_seg - p.length / 4, 0, 0)}" mass="{_f(p.mass / 2)}" '
            f'rgba="0.2 0.4 0.85 1" {geom_common}/>\n'
        )
        for k in range(depth + 1, 0, -1):
            parts.append(f"{'  ' * (k + 1)}</body>\n")
    parts.append("  </worldbody>\n  <equality>\n")
    for b in range(len(lanes_y)):
        parts.append(
            f'    <weld name="r{b}_closure" body1="r{b}_p0a" body2="r{b}_p0" '
            f'solref="{_vec(*weld_solref)}" solimp="{_vec(*weld_solimp)}"/>\n'
        )
    parts.append("  </equality>\n  <actuator>\n")
    kv = sv.kp * sv.kd
    for b in range(len(lanes_y)):
        for j in range(m):
            parts.append(
                f'    <position name="r{b}_s{j}" joint="r{b}_j{j}" kp="{_f(sv.kp)}" '
                f'kv="{_f(kv)}" forcerange="{_vec(-sv.max_torque, sv.max_torque)}"/>\n'
            )
    parts.append("  </actuator>\n</mujoco>\n")
    return "".join(parts)


class MujocoArmband(MujocoBatchedRobot):
    """B ARMBAND rings in one MuJoCo model (same interface and arguments as
    :class:`sims.robots.Armband`).

    Sensors (n = m): joint angles scaled by the inverse target map, clipped to [−1, 1], then wired
    (efference copy + coloured noise). Motors (m): servo targets.

    Args:
        segments: m, number of plates (3 … 128).
        batch_size: B rings, side by side along +y (``lane_spacing`` apart; they never collide).
        physics_dt: Physics step, s (0.01 / integer). None: :func:`auto_physics_dt` (0.005 s at
            m = 13, 0.0025 s at m = 40; docs/mujoco.md).
        solver_iterations: Constraint solver iterations (1 … 1000).
        ground_friction: Coulomb friction of plates on the ground.
        servo_kp: PD gain at m = 13, N·m/rad (scaled by (m/13)^servo_scaling_exponent).
        servo_kd: PD derivative time constant, s (MuJoCo ``kv = kp · kd``).
        max_torque: Torque bound at m = 13, N·m (scaled like servo_kp).
        servo_scaling_exponent: p of the m-scaling (0 = reference, unscaled).
        speed_cap: Largest plate speed, m/s, enforced after each control step (None: off).
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``, in [0, 1).
        sensor_noise: Coloured-noise strength per channel (0: none).
        wiring: False gives bare sensors (no efference copy, no noise).
        lane_spacing: Distance between neighbouring rings of a batch, m.
        lane_offset: Ring b of the batch sits in lane ``lane_offset + b``.
        gui: Accepted for interface parity; MuJoCo robots are always headless here.
        integrator: MuJoCo integrator (``"implicit"``, ``"implicitfast"``, ``"RK4"``, ``"Euler"``).
    """

    def __init__(
        self,
        segments: int = 13,
        batch_size: int = 1,
        physics_dt: float | None = None,
        solver_iterations: int = 50,
        ground_friction: float = 0.8,
        servo_kp: float = 5.0,
        servo_kd: float = 0.01,
        max_torque: float = 50.0,
        servo_scaling_exponent: float = 1.5,
        speed_cap: float | None = 10.0,
        efference_weight: float = 0.75,
        sensor_noise: float = 0.05,
        wiring: bool = True,
        lane_spacing: float = 6.0,
        lane_offset: int = 0,
        gui: bool = False,
        integrator: str = "implicit",
    ) -> None:
        m = check_int("segments", segments, 3, 128)
        p_exp = check_float("servo_scaling_exponent", servo_scaling_exponent, 0.0, 4.0)
        kp = check_float("servo_kp", servo_kp, 0.0, 1e4, low_open=True)
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        if physics_dt is None:
            physics_dt = auto_physics_dt(
                armband_description(m, servo_kp=kp, servo_scaling_exponent=p_exp)
            )
        physics = PhysicsSpec(
            physics_dt=check_physics_dt(physics_dt),
            solver_iterations=check_int("solver_iterations", solver_iterations, 1, 1000),
            ground_friction=check_float("ground_friction", ground_friction, 0.0, 10.0),
            speed_cap=None
            if speed_cap is None
            else check_float("speed_cap", speed_cap, 0.0, 1000.0, low_open=True),
        )
        desc = armband_description(
            m,
            servo_kp=kp,
            servo_kd=check_float("servo_kd", servo_kd, 0.0, 10.0),
            max_torque=check_float("max_torque", max_torque, 0.0, 1e5, low_open=True),
            servo_scaling_exponent=p_exp,
            wiring=check_wiring(efference_weight, sensor_noise, wiring, "coloured"),
            physics=physics,
        )
        self.lane_offset = check_int("lane_offset", lane_offset, 0, 100000)
        self.lane_spacing = check_float("lane_spacing", lane_spacing, 2.0, 1e4)
        super().__init__(
            n_sensors=m,
            n_motors=m,
            batch_size=batch_size,
            physics=physics,
            wiring=desc.wiring,
            gui=gui,
        )
        self.integrator = integrator
        self.description: ArmbandDescription = desc
        self.segments = m
        self.segment_length = desc.segment_length
        self.arena_bounds = None
        sv = desc.servo_spec
        self._span = sv.theta_max - sv.theta_min
        self.speed_cap_hits = 0

    # ------------------------------------------------------------------ build
    def _xml(self) -> str:
        lanes = [(self.lane_offset + b) * self.lane_spacing for b in range(self.batch_size)]
        return armband_mjcf(self.description, lanes, integrator=self.integrator)

    def _bind(self) -> None:
        mj, model = self.mujoco, self._model
        bsz, m = self.batch_size, self.segments

        def bid(name: str) -> int:
            return mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, name)

        self._plate_ids = np.array(
            [[bid(f"r{b}_p{n}") for n in range(m)] for b in range(bsz)], dtype=np.int64
        )
        self._half_ids = np.array([bid(f"r{b}_p0a") for b in range(bsz)], dtype=np.int64)
        jid = np.array(
            [
                [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, f"r{b}_j{j}") for j in range(m)]
                for b in range(bsz)
            ]
        )
        self._qadr = model.jnt_qposadr[jid]
        self._vadr = model.jnt_dofadr[jid]
        root = np.array(
            [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, f"r{b}_root") for b in range(bsz)]
        )
        self._dof_slices = [
            slice(int(model.jnt_dofadr[r]), int(model.jnt_dofadr[r]) + 6 + m) for r in root
        ]
        self._all_bodies = np.concatenate([self._plate_ids, self._half_ids[:, None]], axis=1)

    def _initial_controls(self) -> None:
        # targets = the angles of the built ring (θ = 0): it starts as the regular polygon
        self._data.ctrl[:] = 0.0

    # ------------------------------------------------------------------ act / read
    def targets(self, y: np.ndarray) -> np.ndarray:
        """Servo targets θ* (rad) for motor values ``y`` [B, m]."""
        sv = self.description.servo_spec
        return (y + 1.0) * (self._span / 2.0) + sv.theta_min

    def _apply(self, y: np.ndarray) -> None:
        self._data.ctrl[:] = self.targets(y).reshape(-1)

    def joint_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """Angles and velocities of all m joints, [B, m] each."""
        d = self.data
        return d.qpos[self._qadr], d.qvel[self._vadr]

    def _read_sensors(self) -> np.ndarray:
        sv = self.description.servo_spec
        q, _ = self.joint_angles()
        return np.clip(2.0 * (q - sv.theta_min) / self._span - 1.0, -1.0, 1.0)

    def _after_control_step(self) -> None:
        cap = self.physics.speed_cap
        if cap is None:
            return
        bsz = self.batch_size
        speeds = np.linalg.norm(self._body_lin_vel(self._all_bodies.reshape(-1)), axis=1)
        top = speeds.reshape(bsz, -1).max(axis=1)
        for b in np.flatnonzero(top > cap):
            self._data.qvel[self._dof_slices[b]] *= cap / top[b]
            self.speed_cap_hits += 1
        if np.any(top > cap):
            self.mujoco.mj_forward(self._model, self._data)

    # ------------------------------------------------------------------ state
    def _state(self) -> RobotState:
        mj, d = self.mujoco, self.data
        bsz, m = self.batch_size, self.segments
        ids = self._plate_ids
        flat = ids.reshape(-1)
        pos = d.xipos[flat].reshape(bsz, m, 3)  # plate centres (plates 1 … m − 1: the COM)
        pos[:, 0] = d.xpos[ids[:, 0]]  # plate 0's centre is its root half's frame
        quat = quat_wxyz_to_xyzw(d.xquat[flat]).reshape(bsz, m, 4)
        rot = d.xmat[flat].reshape(bsz, m, 3, 3)
        mj.mj_subtreeVel(self._model, d)
        roots = ids[:, 0]
        com = d.subtree_com[roots].copy()
        vel = d.subtree_linvel[roots].copy()
        axis = rot[:, :, :, 1].mean(axis=1)
        dvec = np.stack([axis[:, 1], -axis[:, 0], np.zeros(bsz)], axis=1)
        nd = np.linalg.norm(dvec, axis=1, keepdims=True)
        dvec = np.where(nd > 1e-12, dvec / np.maximum(nd, 1e-300), np.array([1.0, 0.0, 0.0]))
        v = self.description.roll_sign * np.einsum("bi,bi->b", vel, dvec)
        heading = np.arctan2(dvec[:, 1], dvec[:, 0])
        wz = d.cvel[flat, 2].reshape(bsz, m).mean(axis=1)
        poses = np.concatenate([pos, quat], axis=2)
        # gap: the plate-0 corners as placed by its two welded halves
        p = self.description.plate
        corners = np.array(
            [[sx * p.length / 2, sy * p.width / 2, 0.0] for sx in (-1, 1) for sy in (-1, 1)]
        )
        half_seg = self.description.segment_length / 2
        r0 = d.xmat[roots].reshape(bsz, 3, 3)
        ra = d.xmat[self._half_ids].reshape(bsz, 3, 3)
        a = d.xpos[roots][:, None, :] + np.einsum("bij,kj->bki", r0, corners)
        local_a = corners + np.array([half_seg, 0.0, 0.0])  # p0a's frame sits on hinge m − 1
        z = d.xpos[self._half_ids][:, None, :] + np.einsum("bij,kj->bki", ra, local_a)
        gap = np.linalg.norm(a - z, axis=2).max(axis=1)
        return RobotState(com, vel, v, wz, heading, poses, gap)
