# Snake (catalogue, docs/robots.md "The catalogue: snake and hexapod"): `robot=snake`. A chain of
# capsules lying on the ground, hinged between neighbours, written as MJCF (MuJoCo) or URDF
# (PyBullet) from sims.robots.catalogue.SnakeSpec and run as a model-file robot. Defaults: the
# authors' guidingCMC/Snake (LPZRobots SchlangeServo). Schema: sims.robots.configs.SnakeConfig.
_target_: sims.robots.catalogue.Snake  # the robot class
engine: mujoco  # physics engine: mujoco (reads the generated MJCF) or pybullet (the generated URDF)
batch_size: 1  # B robots, each in its own lane along +y.
segments: 14  # number of capsules, 2 … 64 (segments − 1 hinges = motors = sensors).
segment_length: 0.8  # centre-to-centre distance of neighbours = the capsule's cylinder length, m.
radius: 0.16  # capsule radius, m.
segment_mass: 0.1  # mass of one capsule, kg.
joint_limit: 0.7853981633974483  # each hinge's range is ±joint_limit, rad (π/4), in (0, π/2].
hinges: planar  # planar (every axis vertical: bends in the ground plane) or alternating (vertical, horizontal, …).
friction: 0.5  # Coulomb friction coefficient capsule-ground (isotropic; the authors' is 0.01 along the chain).
cmc_shift: 1  # default cross-motor map: motor i learns from motor (i + cmc_shift) mod m (the authors: 8 of 13).
physics_dt: null  # physics step, s (0.01 / integer); null: 0.002.
sensors: angles  # angles (each hinge's angle over its range in [-1, 1]) or angles+velocities.
servo_kp: 5.0  # PD gain of every hinge servo, N·m/rad (the authors' motor power 5); null: the model robot's inertia rule.
servo_kd: 0.05  # PD derivative time constant, s (the authors' joint damping 0.05); null: 0.0446.
max_torque: 10.0  # torque bound of every hinge servo, N·m; null: the model robot's rule.
speed_cap: 10.0  # largest link speed, m/s (null: off).
lane_spacing: null  # distance between robots of a batch, m; null: twice the robot's extent + 1 m (12.6 m).
lane_offset: 0  # robot b sits in lane lane_offset + b (lane_offset=b reproduces robot b of a batch).
efference_weight: 0.75  # weight of the efference copy y_{t-1} in the sensor wiring, in [0, 1).
sensor_noise: 0.05  # coloured-noise strength per sensor channel.
wiring: true  # false: bare sensors (no efference copy, no noise).
gui: false  # open the PyBullet GUI (if a display exists).
integrator: null  # MuJoCo only: implicit (null), implicitfast, RK4, Euler.
