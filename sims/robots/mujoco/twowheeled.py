"""TWOWHEELED in MuJoCo: a capsule body at axle height between two velocity-driven wheels.

The same :class:`~sims.robots.description.TwoWheeledDescription` as PyBullet's builder and the same
arena layout (:func:`sims.robots.arena.obstacle_layout`), as static MJCF geoms. Wheel motors are
MuJoCo ``velocity`` actuators ``τ = clip(kv (ω* − ω), ±max_torque)``; PyBullet's velocity motor is
a constraint that reaches ω* whenever the torque bound allows, which a large ``kv`` (integrated
implicitly) reproduces to within ``max_torque / kv`` rad/s.

Friction: PyBullet multiplies the two surfaces' coefficients (the ground and arena carry 1.0, so
the robot's own coefficients act); MuJoCo takes the larger one, unless one geom has a higher
``priority``. The robot's geoms get priority 1, so here too the robot's coefficients act.
"""

from __future__ import annotations

import math

import numpy as np

from ..arena import ArenaSpec, arena_spec, obstacle_layout
from ..base import RobotState, check_float, check_int, check_physics_dt, check_wiring
from ..description import PhysicsSpec, TwoWheeledDescription, WheelSpec, twowheeled_description
from .armband import INTEGRATORS, _f, _vec, ground_xml, world_header
from .base import (
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    MujocoBatchedRobot,
    quat_wxyz_to_xyzw,
)

__all__ = ["MujocoTwoWheeled", "twowheeled_mjcf", "arena_xml", "WHEEL_KV"]

#: Gain of the wheels' velocity actuators, N·m·s/rad (saturation at 5 N·m for 0.1 rad/s error).
WHEEL_KV = 50.0


def arena_xml(spec: ArenaSpec, offset: tuple[float, float], prefix: str) -> str:
    """Static walls and boxes of ``spec`` centred at ``offset`` (empty for a plane)."""
    if spec.kind == "plane":
        return ""
    ox, oy = offset
    h = spec.size / 2
    t = spec.wall_thickness
    walls = [
        ((ox, oy + h + t / 2), (h + t, t / 2)),
        ((ox, oy - h - t / 2), (h + t, t / 2)),
        ((ox + h + t / 2, oy), (t / 2, h + t)),
        ((ox - h - t / 2, oy), (t / 2, h + t)),
    ]
    items = [(p, e, 0.0, spec.wall_height) for p, e in walls]
    items += [
        ((ox + o.x, oy + o.y), (o.hx, o.hy), o.yaw, spec.obstacle_height)
        for o in obstacle_layout(spec)
    ]
    out = []
    for i, ((px, py), (ex, ey), yaw, height) in enumerate(items):
        out.append(
            f'    <geom name="{prefix}wall{i}" type="box" size="{_vec(ex, ey, height / 2)}" '
            f'pos="{_vec(px, py, height / 2)}" euler="{_vec(0, 0, yaw)}" '
            f'friction="{_f(spec.friction)} 0.005 0.0001" rgba="0.6 0.6 0.65 1" '
            f'contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}"/>\n'
        )
    return "".join(out)


def twowheeled_mjcf(
    description: TwoWheeledDescription,
    arena: ArenaSpec,
    offsets: list[tuple[float, float]],
    *,
    integrator: str = "implicit",
    wheel_kv: float = WHEEL_KV,
) -> str:
    """MJCF of B TWOWHEELED robots, robot b (with its arena copy) centred at ``offsets[b]``."""
    d = description
    w = d.wheel
    common = f'priority="1" contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}"'
    along_x = _vec(math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0)
    along_y = _vec(math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0)
    # inertia of the body: PyBullet's box approximation of the capsule's bounding box
    lx = d.body_length + 2 * d.body_radius
    ly = lz = 2 * d.body_radius
    mb = d.body_mass
    inertia = _vec(mb * (ly**2 + lz**2) / 12, mb * (lx**2 + lz**2) / 12, mb * (lx**2 + ly**2) / 12)
    parts = [world_header(d.physics, integrator, name="twowheeled"), "  <worldbody>\n"]
    parts.append(ground_xml())
    for b, (ox, oy) in enumerate(offsets):
        r = f"r{b}_"
        parts.append(arena_xml(arena, (ox, oy), f"a{b}_"))
        parts.append(
            f'    <body name="{r}body" pos="{_vec(ox, oy, w.radius + 1e-3)}">\n'
            f'      <freejoint name="{r}root"/>\n'
            f'      <inertial pos="{_vec(0, 0, -d.body_com_drop)}" mass="{_f(mb)}" '
            f'diaginertia="{inertia}"/>\n'
            f'      <geom name="{r}capsule" type="capsule" '
            f'size="{_vec(d.body_radius, d.body_length / 2)}" pos="{_vec(0, 0, d.body_lift)}" '
            f'quat="{along_x}" friction="{_f(d.body_friction)} 0.005 0.0001" '
            f'rgba="0.2 0.5 0.9 1" {common}/>\n'
        )
        for i, side in enumerate((1.0, -1.0)):
            parts.append(
                f'      <body name="{r}wheel{i}" pos="{_vec(0, side * w.offset, 0)}">\n'
                f'        <joint name="{r}w{i}" type="hinge" axis="0 1 0"/>\n'
                f'        <geom name="{r}tyre{i}" type="cylinder" '
                f'size="{_vec(w.radius, w.width / 2)}" quat="{along_y}" mass="{_f(w.mass)}" '
                f'friction="{_f(w.friction)} 0.005 0.0001" rgba="0.15 0.15 0.15 1" {common}/>\n'
                "      </body>\n"
            )
        parts.append("    </body>\n")
    parts.append("  </worldbody>\n  <actuator>\n")
    for b in range(len(offsets)):
        for i in range(2):
            parts.append(
                f'    <velocity name="r{b}_m{i}" joint="r{b}_w{i}" kv="{_f(wheel_kv)}" '
                f'forcerange="{_vec(-w.max_torque, w.max_torque)}"/>\n'
            )
    parts.append("  </actuator>\n</mujoco>\n")
    return "".join(parts)


class MujocoTwoWheeled(MujocoBatchedRobot):
    """B TWOWHEELED robots in one MuJoCo model, each in its own copy of the arena (same interface
    and arguments as :class:`sims.robots.TwoWheeled`).

    Motors: ``ω*_i = max_speed · clip(y_i, −1, 1)``; wheel 0 is the left (+y) wheel. Sensors: the
    wheel speeds / max_speed, clipped to [−1, 1], then wired.

    Args:
        batch_size: B robots (own arena each with ``"obstacles"``, ``lane_spacing`` apart on a
            ``"plane"``); they never collide.
        arena: ``"obstacles"`` or ``"plane"``.
        arena_size: Inner side of the walled square, m (2 … 1000).
        n_obstacles: Number of boxes (0 … 1000).
        obstacle_seed: Seed of the obstacle layout.
        physics_dt: Physics step, s (0.01 / integer).
        solver_iterations: Constraint solver iterations.
        ground_friction: Unused (kept for symmetry, as in PyBullet).
        wheel_friction: Tyre friction coefficient.
        body_friction: Capsule friction coefficient.
        max_wheel_speed: rad/s at |y| = 1.
        max_wheel_torque: N·m.
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``.
        sensor_noise: Noise strength per channel.
        noise: ``"white"`` or ``"coloured"``.
        wiring: False: bare sensors.
        lane_spacing: Robot spacing on the plane, m.
        lane_offset: Robot b of the batch sits in lane ``lane_offset + b``.
        gui: Accepted for interface parity (headless).
        integrator: MuJoCo integrator.
    """

    def __init__(
        self,
        batch_size: int = 1,
        arena: str = "obstacles",
        arena_size: float = 10.0,
        n_obstacles: int = 15,
        obstacle_seed: int = 0,
        physics_dt: float = 0.01,
        solver_iterations: int = 50,
        ground_friction: float = 0.8,
        wheel_friction: float = 3.0,
        body_friction: float = 0.3,
        max_wheel_speed: float = 12.0,
        max_wheel_torque: float = 5.0,
        efference_weight: float = 0.0,
        sensor_noise: float = 0.05,
        noise: str = "white",
        wiring: bool = True,
        lane_spacing: float = 5.0,
        lane_offset: int = 0,
        gui: bool = False,
        integrator: str = "implicit",
    ) -> None:
        self.arena: ArenaSpec = arena_spec(arena, arena_size, n_obstacles, obstacle_seed)
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        physics = PhysicsSpec(
            physics_dt=check_physics_dt(physics_dt),
            solver_iterations=check_int("solver_iterations", solver_iterations, 1, 1000),
            ground_friction=check_float("ground_friction", ground_friction, 0.0, 10.0),
            speed_cap=None,
        )
        wheel = WheelSpec(
            friction=check_float("wheel_friction", wheel_friction, 0.0, 10.0),
            max_speed=check_float("max_wheel_speed", max_wheel_speed, 0.0, 1000.0, low_open=True),
            max_torque=check_float(
                "max_wheel_torque", max_wheel_torque, 0.0, 1000.0, low_open=True
            ),
        )
        desc = twowheeled_description(
            wiring=check_wiring(efference_weight, sensor_noise, wiring, noise),
            physics=physics,
            body_friction=check_float("body_friction", body_friction, 0.0, 10.0),
            wheel=wheel,
        )
        self.lane_offset = check_int("lane_offset", lane_offset, 0, 100000)
        self.lane_spacing = check_float("lane_spacing", lane_spacing, 1.5, 1e4)
        super().__init__(
            n_sensors=2,
            n_motors=2,
            batch_size=batch_size,
            physics=physics,
            wiring=desc.wiring,
            gui=gui,
        )
        self.integrator = integrator
        self.description: TwoWheeledDescription = desc
        self.segment_length = None
        self.arena_bounds = self.arena.bounds
        self._offsets = [self.robot_offset(b) for b in range(self.batch_size)]

    def robot_offset(self, b: int) -> tuple[float, float]:
        """World (x, y) of robot b's start point (its arena's centre)."""
        b = self.lane_offset + b
        if self.arena.kind == "plane":
            return (0.0, b * self.lane_spacing)
        return (b * (self.arena.size + 2 * self.arena.wall_thickness + 2.0), 0.0)

    # ------------------------------------------------------------------ build
    def _xml(self) -> str:
        return twowheeled_mjcf(
            self.description, self.arena, self._offsets, integrator=self.integrator
        )

    def _bind(self) -> None:
        mj, model = self.mujoco, self._model

        def bid(name: str) -> int:
            return mj.mj_name2id(model, mj.mjtObj.mjOBJ_BODY, name)

        bsz = self.batch_size
        self._body_ids = np.array([bid(f"r{b}_body") for b in range(bsz)])
        self._wheel_ids = np.array([[bid(f"r{b}_wheel{i}") for i in range(2)] for b in range(bsz)])
        jid = np.array(
            [
                [mj.mj_name2id(model, mj.mjtObj.mjOBJ_JOINT, f"r{b}_w{i}") for i in range(2)]
                for b in range(bsz)
            ]
        )
        self._vadr = model.jnt_dofadr[jid]

    # ------------------------------------------------------------------ act / read
    def _apply(self, y: np.ndarray) -> None:
        self._data.ctrl[:] = (self.description.wheel.max_speed * y).reshape(-1)

    def _read_sensors(self) -> np.ndarray:
        qd = self.data.qvel[self._vadr]
        return np.clip(qd / self.description.wheel.max_speed, -1.0, 1.0)

    def _state(self) -> RobotState:
        mj, d = self.mujoco, self.data
        bsz = self.batch_size
        mj.mj_subtreeVel(self._model, d)
        body = self._body_ids
        com = d.subtree_com[body].copy()
        vel = d.subtree_linvel[body].copy()
        rot = d.xmat[body].reshape(bsz, 3, 3)
        fwd = rot[:, :, 0]
        heading = np.arctan2(fwd[:, 1], fwd[:, 0])
        bv = self._body_lin_vel(body)  # the body's centre of mass, as PyBullet's base velocity
        v = bv[:, 0] * np.cos(heading) + bv[:, 1] * np.sin(heading)
        wz = d.cvel[body, 2].copy()
        ids = np.concatenate([body[:, None], self._wheel_ids], axis=1).reshape(-1)
        poses = np.concatenate([d.xpos[ids], quat_wxyz_to_xyzw(d.xquat[ids])], axis=1)
        return RobotState(com, vel, v, wz, heading, poses.reshape(bsz, 3, 7), np.zeros(bsz))
