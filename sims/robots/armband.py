"""ARMBAND: a ring of m hinged plates (the reference's SliderWheelie), in any engine.

Everything that is the robot lives here: the argument checks, the description, the servo target
map and the sensor map, the lanes of a batch, and the state (centre of mass, rolling speed,
heading, closure gap) from the raw plate poses an engine backend reads. The engines build the
ring from the same :class:`~sims.robots.description.ArmbandDescription` (docs/robots.md;
docs/mujoco.md for MuJoCo's settings).
"""

from __future__ import annotations

import numpy as np

from .base import BatchedRobot, RobotState, check_wiring, physics_spec
from .checks import check_float, check_int
from .description import ArmbandDescription, armband_description
from .engines import Links, check_engine
from .geometry import quat_to_mats

__all__ = ["Armband", "auto_physics_dt", "SEGMENTS", "STIFFNESS_STEP_LIMIT", "STIFFNESS"]

#: The ring sizes m the ARMBAND is built with (the smallest and the largest number of plates).
SEGMENTS: tuple[int, int] = (3, 128)

#: Per engine: (largest physics step, s; largest ``kp · physics_dt²``, N·m·s²/rad) of the default
#: step (docs/robots.md §3, docs/mujoco.md). PyBullet: kp 36 at 0.005 s (9e-4) and kp 120 at
#: 0.0025 s (7.5e-4) blew up in open loop, kp 27 at 0.005 s (6.7e-4) rolled but blew up under
#: chatter; 3.4e-4 and below held everything tried. MuJoCo: the reference ring (kp 5) at 0.01 s
#: (5e-4) broke up after 27–36 s of random commands, at 0.005 s (1.25e-4) it held 10 minutes; the
#: m = 40 ring (kp 27) left the weld open at 0.005 s (6.7e-4) and held at 0.0025 s (1.7e-4).
#: MuJoCo's largest step is 0.00125 s for accuracy, not stability: the m = 13 ring's fast guided
#: mode (γ_S 0.01) rolls forward (k = 1) at 0.1–0.2 m/s at 0.005 s, 2.2–2.7 at 0.0025 s and
#: 3.2–3.7 at 0.00125 s, backward at 3.1–3.5, 3.9–4.4 and 4.3–4.5: the two directions are 41 %
#: apart at 0.0025 s, 19–21 % at 0.00125 s, 10–12 % at 0.000625 s (docs/fidelity.md 3(k)).
STIFFNESS: dict[str, tuple[float, float]] = {"pybullet": (0.005, 5e-4), "mujoco": (0.00125, 1.75e-4)}

#: PyBullet's stiffness limit (the default engine's), for config checks.
STIFFNESS_STEP_LIMIT = STIFFNESS["pybullet"][1]


def auto_physics_dt(description: ArmbandDescription, engine: str = "pybullet") -> float:
    """The largest step ``dt_max / 2^k`` (s) with ``kp · dt² ≤`` the engine's limit.

    PyBullet: 0.005 s up to m = 32, 0.0025 s up to 82, 0.00125 s above. MuJoCo: 0.00125 s up to
    m = 103, 0.000625 s above.
    """
    dt, limit = STIFFNESS[engine]
    while description.servo_spec.kp * dt * dt > limit * (1 + 1e-9) and dt > 1e-4:
        dt /= 2.0
    return dt


class Armband(BatchedRobot):
    """B ARMBAND rings in one world, side by side along +y (``lane_spacing`` apart, never colliding).

    Sensors (n = m): joint angles scaled by the inverse target map (not clipped, as in the reference,
    so they reach the stops' −1.19 … +1.41; ``clip_sensors=True`` clips them to [−1, 1]), then wired
    (efference copy + coloured noise, see :class:`WiringSpec`). Motors (m): servo targets
    ``θ* = (y + 1)(θmax − θmin)/2 + θmin``. Forward rolling (``state().v > 0``) moves the ring
    towards +x of its frame and of the world.

    Args:
        segments: m, number of plates (3 … 128).
        batch_size: B rings.
        physics_dt: Physics step, s (0.01 / integer). None: :func:`auto_physics_dt` of the engine.
        solver_iterations: Constraint solver iterations (1 … 1000).
        ground_friction: Coulomb friction of plates on the ground.
        servo_kp: PD gain at m = 13, N·m/rad (scaled by (m/13)^servo_scaling_exponent).
        servo_kd: PD derivative time constant, s.
        max_torque: Torque bound at m = 13, N·m (scaled like servo_kp).
        servo_scaling_exponent: p of the m-scaling (0 = reference, unscaled).
        speed_cap: Largest plate speed, m/s, enforced after each control step (None: off).
        clip_sensors: Clip the sensors to [−1, 1] (False, the default: the reference's unclipped
            sensors, which beyond θmin and θmax keep reporting the angle up to the hard stops).
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``, in [0, 1).
        sensor_noise: Coloured-noise strength per channel (0: none).
        wiring: False gives bare sensors (no efference copy, no noise).
        lane_spacing: Distance between neighbouring rings of a batch, m.
        lane_offset: Ring b of the batch sits in lane ``lane_offset + b``: a single ring with
            ``lane_offset=b`` reproduces ring b of a batch (bit for bit in PyBullet).
        gui: Open the PyBullet GUI (only if a display exists); the camera follows ring 0.
        engine: ``"pybullet"`` or ``"mujoco"`` (``pip install gso-torch[mujoco]``).
        integrator: MuJoCo's integrator (``"implicitfast"`` when None, docs/mujoco.md;
            ``"implicit"``, ``"RK4"``, ``"Euler"``); PyBullet takes only None.
        threads: MuJoCo: threads stepping the batch's rings (None: one per core of the machine,
            at most B; 1: the calling thread); the results do not depend on it. PyBullet steps
            its one world in the calling thread.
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
        clip_sensors: bool = False,
        efference_weight: float = 0.75,
        sensor_noise: float = 0.05,
        wiring: bool = True,
        lane_spacing: float = 6.0,
        lane_offset: int = 0,
        gui: bool = False,
        engine: str = "pybullet",
        integrator: str | None = None,
        threads: int | None = None,
    ) -> None:
        m = check_int("segments", segments, *SEGMENTS)
        p_exp = check_float("servo_scaling_exponent", servo_scaling_exponent, 0.0, 4.0)
        kp = check_float("servo_kp", servo_kp, 0.0, 1e4, low_open=True)
        if physics_dt is None:
            shape = armband_description(m, servo_kp=kp, servo_scaling_exponent=p_exp)
            physics_dt = auto_physics_dt(shape, check_engine(engine))
        desc = armband_description(
            m,
            servo_kp=kp,
            servo_kd=check_float("servo_kd", servo_kd, 0.0, 10.0),
            max_torque=check_float("max_torque", max_torque, 0.0, 1e5, low_open=True),
            servo_scaling_exponent=p_exp,
            wiring=check_wiring(efference_weight, sensor_noise, wiring, "coloured"),
            physics=physics_spec(physics_dt, solver_iterations, ground_friction, speed_cap),
        )
        if not isinstance(clip_sensors, bool):
            raise ValueError(f"clip_sensors must be true or false, got {clip_sensors!r}")
        self.clip_sensors = clip_sensors
        self.segments = m
        self.segment_length = desc.segment_length
        sv = desc.servo_spec
        self._theta_min = sv.theta_min
        self._span = sv.theta_max - sv.theta_min
        hs, hw = desc.segment_length / 2, desc.plate.width / 2
        self._edges_last = np.array([[hs, -hw, 0.0], [hs, hw, 0.0]])  # plate m − 1's far edge
        self._edges_first = np.array([[-hs, -hw, 0.0], [-hs, hw, 0.0]])  # plate 0's near edge
        super().__init__(
            desc,
            batch_size=batch_size,
            engine=engine,
            lane_offset=lane_offset,
            lane_spacing=lane_spacing,
            min_lane_spacing=2.0,
            gui=gui,
            integrator=integrator,
            threads=threads,
        )
        self.description: ArmbandDescription = desc

    def _origin(self, lane: int) -> tuple[float, float, float]:
        return (0.0, lane * self.lane_spacing, 0.0)

    def _targets(self, y: np.ndarray) -> np.ndarray:
        return (y + 1.0) * (self._span / 2.0) + self._theta_min

    def targets(self, y: np.ndarray) -> np.ndarray:
        """Servo targets θ* (rad) [B, m] for motor values ``y`` [B, m]."""
        return self._targets(np.asarray(y, dtype=np.float64))

    def _sensors(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        s = 2.0 * (q - self._theta_min) / self._span - 1.0
        return np.clip(s, -1.0, 1.0) if self.clip_sensors else s

    def joint_angles(self) -> np.ndarray:
        """Joint angles [B, m], rad (θ = 0: regular polygon; joint m − 1 closes the ring)."""
        return self.backend.joints()[0]

    def _state(self, links: Links) -> RobotState:
        pos, quat = links.pos, links.quat
        rot = quat_to_mats(quat)  # [B, m, 3, 3]
        com = pos.mean(axis=1)
        vel = links.lin.mean(axis=1)
        axis = rot[:, :, :, 1].mean(axis=1)  # the ring axis, [B, 3]
        d = self.description.roll_sign * np.stack(
            [axis[:, 1], -axis[:, 0], np.zeros(len(axis))], axis=1
        )  # forward: ROLL_SIGN · (axis × ẑ)
        nd = np.linalg.norm(d, axis=1, keepdims=True)
        d = np.where(nd > 1e-12, d / np.maximum(nd, 1e-300), np.array([1.0, 0.0, 0.0]))
        v = np.einsum("bi,bi->b", vel, d)
        heading = np.arctan2(d[:, 1], d[:, 0])
        wz = links.ang[:, :, 2].mean(axis=1)
        # closure gap: the closing hinge's two band edges, on the last and on the first plate
        a = pos[:, -1, None, :] + np.einsum("bij,kj->bki", rot[:, -1], self._edges_last)
        z = pos[:, 0, None, :] + np.einsum("bij,kj->bki", rot[:, 0], self._edges_first)
        gap = np.linalg.norm(a - z, axis=2).max(axis=1)
        poses = np.concatenate([pos, quat], axis=2)
        return RobotState(com, vel, v, wz, heading, poses, gap)
