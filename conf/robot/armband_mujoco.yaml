# ARMBAND in MuJoCo (issue 8): `robot=armband_mujoco robot.segments=13`. Same keys and meaning as
# conf/robot/armband.yaml (one description feeds both engines; docs/mujoco.md), plus `integrator`.
_target_: sims.robots.mujoco.MujocoArmband  # class to build
segments: 13  # m, number of plates (3 … 128).
batch_size: 1  # B robots in one model.
physics_dt: null  # Physics step, s (0.01 / integer); null: largest 0.01/2^k with kp·dt² ≤ 1.75e-4 (0.005 at m = 13, 0.0025 at m = 40).
solver_iterations: 50  # Constraint solver iterations per physics step.
ground_friction: 0.8  # Coulomb friction coefficient plate-ground.
servo_kp: 5.0  # PD gain at m = 13, N·m/rad (MuJoCo position actuator kp).
servo_kd: 0.01  # PD derivative time constant, s (actuator kv = kp · kd).
max_torque: 50.0  # Servo torque bound at m = 13, N·m (actuator forcerange).
servo_scaling_exponent: 1.5  # p: kp and max_torque scale with (m/13)^p.
speed_cap: 10.0  # Largest link speed, m/s (null: off).
efference_weight: 0.75  # Weight of the efference copy y_{t-1} in the sensor wiring.
sensor_noise: 0.05  # Coloured-noise strength per sensor channel.
wiring: true  # False: bare sensors (no efference copy, no noise).
lane_spacing: 6.0  # Distance between robots of a batch, m.
lane_offset: 0  # Robot b sits in lane lane_offset + b (lane_offset=b reproduces robot b of a batch).
gui: false  # No viewer in MuJoCo (headless); frames: sims.robots.mujoco.render_frame.
integrator: implicit  # MuJoCo integrator: implicit (holds the ring at 0.01 s), implicitfast, RK4, Euler.
