"""Typed Hydra config schemas of the robots (register them in Hydra's ConfigStore to check keys).

Each field mirrors a constructor argument of :class:`~sims.robots.Armband` or
:class:`~sims.robots.TwoWheeled` with the same default; ``_target_`` names the class; ``engine`` picks the physics engine. On import,
and only if Hydra is installed, :func:`register` stores them in Hydra's ConfigStore as
``schema/robot/armband`` and ``schema/robot/twowheeled`` (the robot classes never import Hydra).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ArmbandConfig", "TwoWheeledConfig", "register"]


@dataclass
class ArmbandConfig:
    """Schema of ``conf/robot/armband.yaml`` (units in the field docs)."""

    _target_: str = "sims.robots.Armband"
    engine: str = "pybullet"
    """Physics engine: ``pybullet`` or ``mujoco``."""
    segments: int = 13
    """m, number of plates (3 … 128)."""
    batch_size: int = 1
    """B robots in one world."""
    physics_dt: float | None = None
    """Physics step, s (0.01 / integer); null: the engine's stable default (docs/robots.md)."""
    solver_iterations: int = 50
    """Constraint solver iterations per physics step."""
    ground_friction: float = 0.8
    """Coulomb friction coefficient plate-ground."""
    servo_kp: float = 5.0
    """PD gain at m = 13, N·m/rad."""
    servo_kd: float = 0.01
    """PD derivative time constant, s."""
    max_torque: float = 50.0
    """Servo torque bound at m = 13, N·m."""
    servo_scaling_exponent: float = 1.5
    """p: kp and max_torque scale with (m/13)^p."""
    speed_cap: float | None = 10.0
    """Largest link speed, m/s (null: off)."""
    clip_sensors: bool = False
    """Clip the sensors to [-1, 1] (false: the reference's, reporting the angle up to the stops)."""
    efference_weight: float = 0.75
    """Weight of the efference copy y_{t-1} in the sensor wiring."""
    sensor_noise: float = 0.05
    """Coloured-noise strength per sensor channel."""
    wiring: bool = True
    """False: bare sensors (no efference copy, no noise)."""
    lane_spacing: float = 6.0
    """Distance between robots of a batch, m."""
    lane_offset: int = 0
    """Robot b sits in lane lane_offset + b (lane_offset=b reproduces robot b of a batch)."""
    gui: bool = False
    """Open the PyBullet GUI (if a display exists)."""
    integrator: str | None = None
    """MuJoCo's integrator (null: implicit; implicitfast, RK4, Euler); PyBullet: null only."""


@dataclass
class TwoWheeledConfig:
    """Schema of ``conf/robot/twowheeled.yaml`` (units in the field docs)."""

    _target_: str = "sims.robots.TwoWheeled"
    engine: str = "pybullet"
    """Physics engine: ``pybullet`` or ``mujoco``."""
    batch_size: int = 1
    """B robots, each in its own arena copy."""
    arena: str = "obstacles"
    """'obstacles' (walled square with boxes) or 'plane'."""
    arena_size: float = 10.0
    """Inner side of the walled square, m."""
    n_obstacles: int = 15
    """Number of boxes."""
    obstacle_seed: int = 0
    """Seed of the obstacle layout."""
    physics_dt: float = 0.01
    """Physics step, s (0.01 / integer)."""
    solver_iterations: int = 50
    """Constraint solver iterations per physics step."""
    wheel_friction: float = 3.0
    """Tyre friction coefficient."""
    body_friction: float = 0.3
    """Capsule friction coefficient."""
    max_wheel_speed: float = 12.0
    """Wheel speed at |y| = 1, rad/s."""
    max_wheel_torque: float = 5.0
    """Velocity-motor torque bound, N·m."""
    efference_weight: float = 0.0
    """Weight of the efference copy in the wiring."""
    sensor_noise: float = 0.05
    """Noise strength per sensor channel."""
    noise: str = "white"
    """'white' (uniform each step) or 'coloured'."""
    wiring: bool = True
    """False: bare sensors."""
    lane_spacing: float = 5.0
    """Robot spacing on the plane, m."""
    lane_offset: int = 0
    """Robot b sits in lane/arena lane_offset + b."""
    gui: bool = False
    """Open the PyBullet GUI (if a display exists)."""
    integrator: str | None = None
    """MuJoCo's integrator (null: implicit; implicitfast, RK4, Euler); PyBullet: null only."""


def register() -> None:
    """Store the schemas in Hydra's ConfigStore under ``schema/robot`` (no-op without Hydra)."""
    try:
        from hydra.core.config_store import ConfigStore
    except ImportError:  # pragma: no cover - Hydra is a dependency of the runner only
        return
    cs = ConfigStore.instance()
    cs.store(group="schema/robot", name="armband", node=ArmbandConfig)
    cs.store(group="schema/robot", name="twowheeled", node=TwoWheeledConfig)


register()
