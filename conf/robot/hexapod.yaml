# Hexapod (catalogue, docs/robots.md "The catalogue: snake and hexapod"): `robot=hexapod`. A box
# body on six legs, three hinge servos each (hip up/down, hip forward, knee) = 18 motors, standing,
# written as MJCF (MuJoCo) or URDF (PyBullet) from sims.robots.catalogue.HexapodSpec and run as a
# model-file robot. Defaults: the authors' guidingCMC/Hexapod. Schema: sims.robots.configs.HexapodConfig.
_target_: sims.robots.catalogue.Hexapod  # the robot class
engine: mujoco  # physics engine: mujoco (reads the generated MJCF) or pybullet (the generated URDF)
batch_size: 1  # B robots, each in its own lane along +y.
body_length: 1.0  # body box along x, m (the hips spread over 0.9 of it).
body_width: 0.3333333333333333  # body box along y, m (the hips sit on its sides).
body_height: 0.2  # body box along z, m.
body_mass: 0.7  # body mass, kg.
leg_length: 0.6  # thigh + shin, m (each half).
leg_radius: 0.06  # capsule radius of thigh and shin, m.
segment_mass: 0.025  # mass of each thigh and each shin, kg.
hip_range_vertical: 0.39269908169872414  # hip up/down range ±, rad (π/8).
hip_range_horizontal: 0.7853981633974483  # hip back/forward range ±, rad (π/4).
knee_range: 0.7853981633974483  # knee range ±, rad (π/4).
knee_bend: 1.5  # the shin's angle below the thigh at knee angle 0, rad.
friction: 1.0  # Coulomb friction coefficient robot-ground.
physics_dt: null  # physics step, s (0.01 / integer); null: 0.002.
sensors: angles  # angles (each joint's angle over its range in [-1, 1]) or angles+velocities.
servo_kp: null  # PD gain of every servo, N·m/rad; null: (2π·5 Hz)² · I per joint (0.9-4 N·m/rad here).
servo_kd: null  # PD derivative time constant, s; null: 0.0446.
max_torque: null  # torque bound of every servo, N·m; null: kp · range/2 + g·M·r per joint (0.7-2.7 N·m here).
speed_cap: 10.0  # largest link speed, m/s (null: off).
lane_spacing: null  # distance between robots of a batch, m; null: twice the robot's extent + 1 m (2.5 m).
lane_offset: 0  # robot b sits in lane lane_offset + b (lane_offset=b reproduces robot b of a batch).
efference_weight: 0.75  # weight of the efference copy y_{t-1} in the sensor wiring, in [0, 1).
sensor_noise: 0.05  # coloured-noise strength per sensor channel.
wiring: true  # false: bare sensors (no efference copy, no noise).
gui: false  # open the PyBullet GUI (if a display exists).
integrator: null  # MuJoCo only: implicit (null), implicitfast, RK4, Euler.
