"""Engine-agnostic descriptions of the robots (geometry, masses, servo law, sensors, wiring).

These frozen dataclasses are pure data: the engine backends (:mod:`sims.robots.engines.pybullet`,
:mod:`sims.robots.engines.mujoco`) build their worlds from the same objects. Every
number carries SI units (m, kg, s, rad, N·m) and means the same thing in every engine.

Conventions shared by all builders (ARMBAND):

- Plate ``n`` (n = 0 … m−1) of the ring sits at angle ``2πn/m`` around the ring axis; joint ``n``
  hinges plate ``n`` to plate ``(n + 1) mod m``. Joint ``m − 1`` closes the loop.
- A plate's box and its mass are both centred at the plate's centre, half a segment from each of
  its hinges; an engine that places shapes relative to a hinge frame offsets them by that much (a
  box left on the hinge gives the ring a handedness: docs/fidelity.md). Every one of the m joints
  is a hinge with its own servo and stops, the closing one included, so the ring is
  mirror-symmetric: joint ``j`` mirrors joint ``m − 1 − j``.
- A joint angle ``θ = 0`` is the regular polygon; ``θ = −2π/m`` makes the two plates collinear
  (flat); ``θ > 0`` curls the ring further. Hence the sum of all joint angles of a closed ring is 0.
- In the ring's own frame its axis is +y, its plane the x–z plane, plate 0 at the bottom, and
  going from plate n to plate n + 1 at the bottom moves towards +x. The ring starts turned by
  ``start_yaw`` = π about the vertical (axis along world −y), so that forward rolling (``v > 0``,
  fixed by :data:`ROLL_SIGN`) moves the ring towards world +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "ROLL_SIGN",
    "FORWARD_WAVE_D",
    "PlateSpec",
    "ServoSpec",
    "WiringSpec",
    "PhysicsSpec",
    "ArmbandDescription",
    "WheelSpec",
    "TwoWheeledDescription",
    "armband_description",
    "twowheeled_description",
]

#: Sign that turns the world velocity along the ring's geometric rolling direction ``d`` into the
#: reported rolling speed ``v = ROLL_SIGN · (com_vel · d)``. ``d`` is the horizontal perpendicular
#: ``axis × ẑ`` of the ring axis (``+x`` in the ring's own frame, ``−x`` in the world as it
#: starts, turned by ``start_yaw`` = π). Chosen so that the open-loop wave
#: ``y_i = sin(ωt − 4π i D / m)`` with ``D = FORWARD_WAVE_D`` rolls forward (v > 0): that wave travels
#: towards *decreasing* joint index, which is the wave that cross-motor teaching with
#: ``π(i) = (i + k + ⌊m/2⌋) mod m`` and ``k = 1`` favours (motor i copies motor i + ½ wavelength + 1
#: one step later). Flip this single constant if guided runs show the opposite.
ROLL_SIGN: int = -1

#: The value of D in ``y_i = sin(ωt − 4π i D / m)`` that rolls the ring forward (v > 0).
FORWARD_WAVE_D: int = -1


@dataclass(frozen=True)
class PlateSpec:
    """One ARMBAND plate (a box).

    Attributes:
        length: Extent along the ring, m (reference 0.3).
        width: Extent along the ring axis (the band's width), m (reference 1.6).
        thickness: Radial extent, m (reference 0.1).
        mass: kg (reference 0.4).
    """

    length: float = 0.3
    width: float = 1.6
    thickness: float = 0.1
    mass: float = 0.4


@dataclass(frozen=True)
class ServoSpec:
    """Position servo of one ARMBAND joint: target map, bounded PD torque law, hard stops.

    The law runs every physics step: ``τ = clip(kp · (θ* − θ − kd · θ̇), ±max_torque)`` plus, beyond
    the stops ``stop_factor · [θmin, θmax]``, a stiff spring-damper
    ``−stop_stiffness · (θ − stop) − stop_damping · θ̇`` (not clipped).

    Attributes:
        theta_min: Target at y = −1, rad (reference −2π/m).
        theta_max: Target at y = +1, rad (reference π/3).
        kp: Proportional gain, N·m/rad (reference 5 at m = 13; see ``armband_description``).
        kd: Derivative time constant, s (τ = kp (e − kd θ̇); reference 0.01).
        max_torque: Torque bound, N·m (reference 50 at m = 13).
        stop_factor: Hard stops at ``stop_factor · theta_min`` and ``stop_factor · theta_max``.
        stop_stiffness: Spring of the hard stop, N·m/rad.
        stop_damping: Damper of the hard stop, N·m·s/rad.
    """

    theta_min: float
    theta_max: float = math.pi / 3
    kp: float = 5.0
    kd: float = 0.01
    max_torque: float = 50.0
    stop_factor: float = 1.3
    stop_stiffness: float = 50.0
    stop_damping: float = 0.5

    @property
    def stop_low(self) -> float:
        """Lower hard stop, rad."""
        return self.stop_factor * self.theta_min

    @property
    def stop_high(self) -> float:
        """Upper hard stop, rad."""
        return self.stop_factor * self.theta_max

    def target(self, y: float) -> float:
        """Target angle for motor value ``y`` in [−1, 1]: ``(y + 1)(θmax − θmin)/2 + θmin``."""
        return (y + 1.0) * (self.theta_max - self.theta_min) / 2.0 + self.theta_min

    def sensor(self, theta: float) -> float:
        """Inverse of :meth:`target` (unclipped): ``2(θ − θmin)/(θmax − θmin) − 1``."""
        return 2.0 * (theta - self.theta_min) / (self.theta_max - self.theta_min) - 1.0

    def torque(self, q: np.ndarray, qd: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The law above for angles ``q``, velocities ``qd`` and targets θ* (arrays, any shape)."""
        tau = np.clip(self.kp * (target - q - self.kd * qd), -self.max_torque, self.max_torque)
        low = q < self.stop_low
        high = q > self.stop_high
        if low.any() or high.any():
            over = np.where(low, q - self.stop_low, 0.0) + np.where(high, q - self.stop_high, 0.0)
            tau = tau - self.stop_stiffness * over - np.where(low | high, self.stop_damping * qd, 0.0)
        return tau


@dataclass(frozen=True)
class WiringSpec:
    """What the controller reads: ``x = w · y_{t−1} + (1 − w) · (s + noise)``.

    Attributes:
        enabled: False gives the bare sensors ``x = s`` (no efference copy, no noise).
        efference_weight: w in [0, 1) (reference 0.75 for ARMBAND).
        noise_strength: Noise amplitude per channel (reference 0.05).
        noise: ``"coloured"``: ``n ← n + √0.1 · U(−1,1) · strength − 0.1 n`` (reference);
            ``"white"``: ``n = strength · U(−1, 1)`` drawn fresh each step.
    """

    enabled: bool = True
    efference_weight: float = 0.75
    noise_strength: float = 0.05
    noise: str = "coloured"


@dataclass(frozen=True)
class PhysicsSpec:
    """Engine numbers: time steps, solver, contact.

    Attributes:
        physics_dt: Physics step, s. ``control_dt / physics_dt`` must be an integer.
        control_dt: Control step, s (always 0.01: 100 Hz control as in the paper).
        solver_iterations: Constraint solver iterations per physics step.
        gravity: m/s².
        ground_friction: Coulomb friction coefficient of the ground (and the robot's own surfaces
            unless the robot says otherwise).
        speed_cap: Largest linear speed of any link, m/s, enforced after each control step by
            scaling all generalised velocities of the robot (None: no cap). Reference: 10 m/s.
    """

    physics_dt: float = 0.005
    control_dt: float = 0.01
    solver_iterations: int = 50
    gravity: float = 9.81
    ground_friction: float = 0.8
    speed_cap: float | None = 10.0

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.control_dt / self.physics_dt))


@dataclass(frozen=True)
class ArmbandDescription:
    """ARMBAND: a closed ring of ``segments`` hinged plates (the reference's SliderWheelie).

    Attributes:
        segments: Number of plates and joints m (≥ 3).
        segment_length: Hinge-to-hinge distance, m (0.4): the polygon's side.
        plate: Geometry and mass of each plate.
        servo: Servo law (already scaled for this m).
        wiring: Sensor wiring.
        physics: Engine numbers.
        roll_sign: :data:`ROLL_SIGN`.
        start_yaw: Turn of the ring about the vertical at the start, rad (π: forward is +x).
    """

    segments: int
    segment_length: float = 0.4
    plate: PlateSpec = field(default_factory=PlateSpec)
    servo: ServoSpec | None = None
    wiring: WiringSpec = field(default_factory=WiringSpec)
    physics: PhysicsSpec = field(default_factory=PhysicsSpec)
    roll_sign: int = ROLL_SIGN
    start_yaw: float = math.pi

    @property
    def n_sensors(self) -> int:
        """One joint-angle sensor per joint."""
        return self.segments

    @property
    def n_motors(self) -> int:
        """One servo per joint."""
        return self.segments

    @property
    def circumradius(self) -> float:
        """Ring centre to hinge distance of the regular polygon, m."""
        return self.segment_length / (2.0 * math.sin(math.pi / self.segments))

    @property
    def apothem(self) -> float:
        """Ring centre to plate centre distance of the regular polygon, m."""
        return self.segment_length / (2.0 * math.tan(math.pi / self.segments))

    @property
    def servo_spec(self) -> ServoSpec:
        """The servo (never None once built by :func:`armband_description`)."""
        if self.servo is None:
            return ServoSpec(theta_min=-2.0 * math.pi / self.segments)
        return self.servo


def armband_description(
    segments: int = 13,
    *,
    servo_kp: float = 5.0,
    servo_kd: float = 0.01,
    max_torque: float = 50.0,
    servo_scaling_exponent: float = 1.5,
    wiring: WiringSpec | None = None,
    physics: PhysicsSpec | None = None,
    plate: PlateSpec | None = None,
) -> ArmbandDescription:
    """Build the ARMBAND description, scaling the servo with the ring size.

    ``kp = servo_kp · s`` and ``max_torque = max_torque · s`` with
    ``s = max(1, m/13)^p`` and ``p = servo_scaling_exponent``: the bending moment of a ring under
    its own weight grows with (weight × radius) ∝ m², so p = 2 keeps large rings as (un)stiff
    relative to gravity as the reference's 13-plate ring (see docs/robots.md); rings with fewer
    than 13 plates keep the reference servo (weakening it stops a 6-plate ring from rolling).
    p = 0 gives the reference's unscaled servo for every m.

    Args:
        segments: m, the number of plates (≥ 3).
        servo_kp: kp at m = 13, N·m/rad.
        servo_kd: Derivative time constant, s.
        max_torque: Torque bound at m = 13, N·m.
        servo_scaling_exponent: p (0 … 4).
        wiring: Sensor wiring (default: reference wiring).
        physics: Engine numbers (default :class:`PhysicsSpec`).
        plate: Plate geometry (default: reference).

    Returns:
        The frozen description.
    """
    scale = max(1.0, segments / 13.0) ** servo_scaling_exponent
    servo = ServoSpec(
        theta_min=-2.0 * math.pi / segments,
        theta_max=math.pi / 3,
        kp=servo_kp * scale,
        kd=servo_kd,
        max_torque=max_torque * scale,
    )
    return ArmbandDescription(
        segments=segments,
        plate=plate if plate is not None else PlateSpec(),
        servo=servo,
        wiring=wiring if wiring is not None else WiringSpec(),
        physics=physics if physics is not None else PhysicsSpec(),
    )


@dataclass(frozen=True)
class WheelSpec:
    """A TWOWHEELED wheel (cylinder, axis along the body's lateral axis).

    Attributes:
        radius: m (0.25).
        width: Cylinder thickness, m (0.1).
        mass: kg (0.2).
        offset: Lateral distance of each wheel centre from the body axis, m (0.35).
        friction: Coulomb friction of the tyre (3: lets a wheel partly stall at a wall).
        max_speed: Wheel speed at |y| = 1, rad/s (12).
        max_torque: Velocity-motor torque bound, N·m (5).
    """

    radius: float = 0.25
    width: float = 0.1
    mass: float = 0.2
    offset: float = 0.35
    friction: float = 3.0
    max_speed: float = 12.0
    max_torque: float = 5.0


@dataclass(frozen=True)
class TwoWheeledDescription:
    """TWOWHEELED (the reference's Nimm2): a capsule body dragging between two driven wheels.

    The capsule lies along the driving direction (body +x), centred on the axle, its radius
    0.02 m smaller than the wheels': the wheels carry the weight and the capsule touches
    the ground only when the body pitches (≈ 5°). Centred, the robot is the same robot upside down
    (the reference's Nimm2 is, too), so a flip, which the 10 N·m wheel reaction can cause, leaves its
    wheels on the ground; a capsule lifted off the axle by ``body_lift`` would rest on the ground
    after a flip with both wheels in the air (docs/fidelity.md, 3f). Motor i sets wheel i's
    target speed ``ω* = max_speed · clip(y_i, −1, 1)`` (wheel 0 left, +y side; wheel 1 right);
    positive speed drives the body forward (+x). Sensor i is wheel i's speed / max_speed.

    Attributes:
        body_radius: Capsule radius, m (0.23: the wheel radius less 0.02 m of ground clearance;
            the reference's 0.25 equals its wheel radius, which leaves the whole weight on the
            capsule and the wheels spinning in an engine with rigid contacts).
        body_length: Capsule length between the cap centres, m (0.5).
        body_mass: kg (4).
        body_friction: Coulomb friction of the capsule on the ground.
        body_lift: Height of the capsule's axis above the wheel axle, m (0: centred, the same
            clearance above and below; any other value strands the robot once it flips).
        body_com_drop: Depth of the body's centre of mass below the axle, m: a pendulum that keeps
            the body level, so the wheels, not the dragging body, carry the weight.
        wheel: The two wheels.
        wiring: Sensor wiring (default: no efference copy, white uniform noise ±0.05).
        physics: Engine numbers (0.01 s steps suffice here).
    """

    body_radius: float = 0.23
    body_length: float = 0.5
    body_mass: float = 4.0
    body_friction: float = 0.3
    body_lift: float = 0.0
    body_com_drop: float = 0.1
    wheel: WheelSpec = field(default_factory=WheelSpec)
    wiring: WiringSpec = field(
        default_factory=lambda: WiringSpec(efference_weight=0.0, noise_strength=0.05, noise="white")
    )
    physics: PhysicsSpec = field(
        default_factory=lambda: PhysicsSpec(physics_dt=0.01, speed_cap=None)
    )

    @property
    def n_sensors(self) -> int:
        """Two wheel-speed sensors."""
        return 2

    @property
    def n_motors(self) -> int:
        """Two wheel motors."""
        return 2


def twowheeled_description(
    *,
    wiring: WiringSpec | None = None,
    physics: PhysicsSpec | None = None,
    body_friction: float = 0.3,
    wheel: WheelSpec | None = None,
) -> TwoWheeledDescription:
    """Build the TWOWHEELED description (defaults: the reference's Nimm2 numbers)."""
    kwargs: dict = {"body_friction": body_friction}
    if wiring is not None:
        kwargs["wiring"] = wiring
    if physics is not None:
        kwargs["physics"] = physics
    if wheel is not None:
        kwargs["wheel"] = wheel
    return TwoWheeledDescription(**kwargs)
