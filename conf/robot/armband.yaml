# ARMBAND (ring of hinged plates): `robot=armband robot.segments=13`. Units in the comments.
# Schema: sims.robots.configs.ArmbandConfig
_target_: sims.robots.Armband  # the robot class (any engine)
engine: pybullet  # physics engine: pybullet or mujoco (`robot.engine=mujoco`; pip install gso-torch[mujoco]; docs/mujoco.md)
segments: 13  # m, number of plates (3 … 128).
batch_size: 1  # B robots in one world.
physics_dt: null  # Physics step, s (0.01 / integer); null: the engine's stable default (PyBullet 0.005 up to m = 32; MuJoCo 0.00125 up to m = 103).
solver_iterations: 50  # Constraint solver iterations per physics step.
ground_friction: 0.8  # Coulomb friction coefficient plate-ground.
servo_kp: 5.0  # PD gain at m = 13, N·m/rad.
servo_kd: 0.01  # PD derivative time constant, s.
max_torque: 50.0  # Servo torque bound at m = 13, N·m.
servo_scaling_exponent: 1.5  # p: kp and max_torque scale with (m/13)^p.
speed_cap: 10.0  # Largest link speed, m/s (null: off).
clip_sensors: false  # Clip the sensors to [-1, 1] (false: the reference's, reporting the angle up to the stops; docs/fidelity.md section 4).
efference_weight: 0.75  # Weight of the efference copy y_{t-1} in the sensor wiring.
sensor_noise: 0.05  # Coloured-noise strength per sensor channel.
wiring: true  # False: bare sensors (no efference copy, no noise).
lane_spacing: 6.0  # Distance between robots of a batch, m.
lane_offset: 0  # Robot b sits in lane lane_offset + b (lane_offset=b reproduces robot b of a batch).
gui: false  # Open the PyBullet GUI (if a display exists).
integrator: null  # MuJoCo only: implicitfast (null; docs/mujoco.md), implicit, RK4, Euler.
threads: null  # MuJoCo only: threads stepping the batch's robots (null: one per core of the machine, at most batch_size; 1: the calling thread); results do not depend on it.
