# A robot from a model file: `robot=model robot.file=pkg://pybullet_data/a1/a1.urdf` (docs/robots.md, "Your own robot").
# Schema: sims.robots.configs.ModelConfig (the arguments of sims.robots.ModelRobot). Units in the comments.
_target_: sims.robots.ModelRobot  # the robot class
engine: mujoco  # physics engine: mujoco (reads MJCF .xml and URDF .urdf) or pybullet (URDF only)
file: ""  # the model file: pkg://<installed package>/<path> (e.g. pkg://gymnasium/envs/mujoco/assets/half_cheetah.xml) or a path relative to the working directory
batch_size: 1  # B robots (each in its own lane along +y).
physics_dt: null  # Physics step, s (0.01 / integer); null: the model's own step if it divides 0.01 s and is <= 0.002 s, else 0.002.
sensors: angles  # angles (one per motor joint, its range mapped to [-1, 1]; a wheel: speed / max_speed) or angles+velocities (adds each motor joint's speed / max_speed).
servo_kp: null  # PD gain of every servo, N·m/rad (N/m for a slide); null: (2π·5 Hz)² · I, I the joint's effective inertia, kg·m².
servo_kd: null  # PD derivative time constant, s (tau = kp (e - kd dθ/dt)); null: 1.4 / (2π·5 Hz) = 0.0446 s.
max_torque: null  # Torque bound of every servo and wheel, N·m; null: kp · range/2 + g·M·r per servo, g·M_robot·ρ/n_wheels per wheel.
max_speed: 10.0  # Wheel speed at |y| = 1 and the scale of the speed sensors, rad/s.
speed_cap: 10.0  # Largest link speed, m/s (null: off).
lane_spacing: null  # Distance between robots of a batch, m; null: twice the robot's extent + 1 m.
lane_offset: 0  # Robot b sits in lane lane_offset + b (lane_offset=b reproduces robot b of a batch).
efference_weight: 0.75  # Weight of the efference copy y_{t-1} in the sensor wiring, in [0, 1).
sensor_noise: 0.05  # Coloured-noise strength per sensor channel.
wiring: true  # False: bare sensors (no efference copy, no noise).
gui: false  # Open the PyBullet GUI (if a display exists).
integrator: null  # MuJoCo only: implicit (null), implicitfast, RK4, Euler.
