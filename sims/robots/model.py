"""A robot from any MJCF or URDF file (``robot=model robot.file=PATH``), in MuJoCo or PyBullet.

The file is read into a :class:`~sims.robots.modelfile.ModelDescription` (motors, sensors, servo
law, links, shapes: :mod:`sims.robots.modelfile` says how the wiring is derived); this module is
the robot over it: the target map, the sensor map and the state. docs/robots.md, "Your own robot".
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import torch

from .base import BatchedRobot, RobotState, check_wiring
from .checks import check_float
from .engines import Links, check_engine
from .geometry import quat_to_mats
from .io import wire_sensors
from .modelfile import ModelDescription, read_model

__all__ = ["ModelRobot", "chain_teacher_map", "FLOOR_HALF"]


def chain_teacher_map(n_motors: int) -> list[int]:
    """"Copy the neighbour": motor i is taught by motor i + 1, the last by motor 0 (π(i) = (i + 1)
    mod m). Along a chain of joints this favours a wave running from the last joint to the first
    (each joint does one step later what its neighbour further down the chain did), the cross-motor
    coupling of a snake; a single motor teaches itself."""
    return [(i + 1) % n_motors for i in range(n_motors)]


#: Half the side of the square floor (m, around each robot's start) over which ``area_coverage``
#: counts the visited boxes: a model robot walks on an open plane, there are no walls.
FLOOR_HALF = 10.0


class ModelRobot(BatchedRobot):
    """B robots read from one model file, each in its own lane along +y.

    Motors (m = the motor joints, :mod:`sims.robots.modelfile`): a servo's target
    ``θ* = lo + (y + 1)(hi − lo)/2`` over the joint's range, a wheel's speed ``ω* = max_speed · y``.
    Sensors (n = m, or 2m with ``sensors="angles+velocities"``): a servo's angle mapped back to
    [−1, 1] over its range, a wheel's speed / max_speed (then the joints' speeds / max_speed),
    clipped to [−1, 1], then wired (efference copy on the first m channels, coloured noise on all).
    State: the centre of mass of all links, its velocity ``v`` along +x of the root link's frame
    (projected on the ground), the root's heading and yaw rate, every link's pose.

    Args:
        file: ``pkg://<package>/<path>`` (a file in an installed package) or a path (relative to the
            working directory): MJCF (.xml) or URDF (.urdf). A subclass may give it through
            :meth:`model_file` instead.
        engine: ``"mujoco"`` (reads MJCF and URDF) or ``"pybullet"`` (URDF).
        batch_size: B robots.
        physics_dt: Physics step, s (0.01 / integer); None: the model's own step where it divides
            0.01 s and is at most 0.002 s, else 0.002 s.
        sensors: ``"angles"`` or ``"angles+velocities"``.
        servo_kp: PD gain of every servo, N·m/rad (None: ``(2π·5 Hz)² · I`` per joint).
        servo_kd: PD derivative time constant, s (None: ``1.4 / (2π·5 Hz)``).
        max_torque: Torque bound of every servo and wheel, N·m (None: per joint, see modelfile).
        max_speed: Wheel speed at |y| = 1 and the speed sensors' scale, rad/s.
        speed_cap: Largest link speed, m/s, enforced after each control step (None: off).
        lane_spacing: Distance between robots of a batch, m (None: twice the robot's extent + 1).
        lane_offset: Robot b sits in lane ``lane_offset + b``.
        efference_weight: w of ``x = w y_{t−1} + (1 − w)(s + noise)``, in [0, 1).
        sensor_noise: Coloured-noise strength per channel.
        wiring: False: bare sensors.
        gui: Open the PyBullet GUI (if a display exists).
        integrator: MuJoCo's integrator (None: ``"implicit"``); PyBullet takes only None.
    """

    #: ``dist`` in metres (the runner divides ∫ v dt by this length).
    segment_length: float | None = 1.0
    arena_bounds: tuple[float, float, float, float] | None = (-FLOOR_HALF, FLOOR_HALF, -FLOOR_HALF, FLOOR_HALF)

    def __init__(
        self,
        file: str = "",
        engine: str = "mujoco",
        batch_size: int = 1,
        physics_dt: float | None = None,
        sensors: str = "angles",
        servo_kp: float | None = None,
        servo_kd: float | None = None,
        max_torque: float | None = None,
        max_speed: float = 10.0,
        speed_cap: float | None = 10.0,
        lane_spacing: float | None = None,
        lane_offset: int = 0,
        efference_weight: float = 0.75,
        sensor_noise: float = 0.05,
        wiring: bool = True,
        gui: bool = False,
        integrator: str | None = None,
    ) -> None:
        engine = check_engine(engine)
        desc = read_model(
            self.model_file(file),
            engine,
            sensors=sensors,
            physics_dt=physics_dt,
            servo_kp=None if servo_kp is None else check_float("servo_kp", servo_kp, 0.0, 1e6, low_open=True),
            servo_kd=None if servo_kd is None else check_float("servo_kd", servo_kd, 0.0, 10.0),
            max_torque=None if max_torque is None
            else check_float("max_torque", max_torque, 0.0, 1e6, low_open=True),
            max_speed=check_float("max_speed", max_speed, 0.0, 1e4, low_open=True),
            speed_cap=speed_cap,
            wiring=check_wiring(efference_weight, sensor_noise, wiring, "coloured"),
        )
        spacing = 2.0 * desc.extent + 1.0 if lane_spacing is None else lane_spacing
        super().__init__(
            cast(Any, desc),  # a ModelDescription: its backend is sims.robots.engines.*_model
            batch_size=batch_size,
            engine=engine,
            lane_offset=lane_offset,
            lane_spacing=spacing,
            min_lane_spacing=0.1,
            gui=gui,
            integrator=integrator,
        )
        self.model: ModelDescription = desc  # also self.description (typed as the paper robots')
        self.file = desc.file
        self._lo = np.array([m.low for m in desc.motors])
        self._hi = np.array([m.high for m in desc.motors])
        self._wheel = np.array([m.kind == "wheel" for m in desc.motors])
        self._span = np.where(self._wheel, 1.0, self._hi - self._lo)
        self._masses = np.array(desc.masses)

    # ------------------------------------------------------------------ the file
    def model_file(self, file: str) -> Any:
        """The model file to read (``file`` as given; a subclass may generate one)."""
        return file

    def default_teacher_map(self) -> list[int]:
        """The cross-motor teacher's π when ``teacher.permutation`` is null:
        :func:`chain_teacher_map` (copy the neighbour)."""
        return chain_teacher_map(self.n_motors)

    # ------------------------------------------------------------------ maps
    def _origin(self, lane: int) -> tuple[float, float, float]:
        return (0.0, lane * self.lane_spacing, 0.0)

    def _targets(self, y: np.ndarray) -> np.ndarray:
        servo = self._lo + (y + 1.0) * (self._hi - self._lo) / 2.0
        return np.where(self._wheel, self._hi * y, servo)

    def targets(self, y: np.ndarray) -> np.ndarray:
        """Actuator targets [B, m] (rad, m or rad/s) for motor values ``y`` [B, m]."""
        return self._targets(np.asarray(y, dtype=np.float64))

    def _sensors(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        speed = np.clip(qd / self.model.max_speed, -1.0, 1.0)
        angle = np.clip(2.0 * (q - self._lo) / self._span - 1.0, -1.0, 1.0)
        s = np.where(self._wheel, speed, angle)
        if self.model.sensors == "angles+velocities":
            s = np.concatenate([s, speed], axis=1)
        return s

    def _observe(self) -> torch.Tensor:
        s = self._sensors(*self.backend.joints())
        m = self.n_motors
        if s.shape[1] == m:
            x, self._noise = wire_sensors(s, self.wiring, self._noise, self._uniform, self._last_y)
            return x
        # the efference copy y_{t-1} mixes into the first m channels (one per motor) only
        pad = np.concatenate([self._last_y, s[:, m:]], axis=1)
        x, self._noise = wire_sensors(s, self.wiring, self._noise, self._uniform, pad)
        return x

    def _state(self, links: Links) -> RobotState:
        w = self._masses / self._masses.sum()
        com = np.einsum("l,bli->bi", w, links.pos)
        vel = np.einsum("l,bli->bi", w, links.lin)
        rot = quat_to_mats(links.quat[:, 0])  # the root link, [B, 3, 3]
        heading = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
        v = vel[:, 0] * np.cos(heading) + vel[:, 1] * np.sin(heading)
        wz = links.ang[:, 0, 2].copy()
        poses = np.concatenate([links.pos, links.quat], axis=2)
        return RobotState(com, vel, v, wz, heading, poses, np.zeros(self.batch_size))

    def set_joint_angles(self, q: np.ndarray) -> None:
        """Put the motor joints of all B robots at angles ``q`` [B, m] (rad; m for a slide), e.g. to
        check the wiring; the next :meth:`step` simulates on from there.

        Raises:
            ValueError: If ``q`` has the wrong shape or is not finite.
        """
        arr = np.asarray(q, dtype=np.float64)
        if arr.ndim == 1 and self.batch_size == 1:
            arr = arr[None]
        if arr.shape != (self.batch_size, self.n_motors) or not np.isfinite(arr).all():
            raise ValueError(f"q must be finite, shape [{self.batch_size}, {self.n_motors}], got {list(arr.shape)}")
        self.backend.set_joints(arr)  # type: ignore[attr-defined]

    @property
    def motor_kinds(self) -> tuple[str, ...]:
        """``"servo"`` or ``"wheel"`` of each motor."""
        return tuple(m.kind for m in self.model.motors)

    def __repr__(self) -> str:
        d = self.model
        return (f"ModelRobot({d.name!r}, engine={self.engine!r}, batch_size={self.batch_size}, "
                f"n_motors={self.n_motors}, n_sensors={self.n_sensors}, dt={d.physics.physics_dt:g})")

