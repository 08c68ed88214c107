# TWOWHEELED (Nimm2) in a walled arena with obstacles or on a plane: `robot=twowheeled`.
# Schema: sims.robots.configs.TwoWheeledConfig
_target_: sims.robots.TwoWheeled  # the robot class (any engine)
engine: pybullet  # physics engine: pybullet or mujoco (`robot.engine=mujoco`; pip install gso-torch[mujoco]; docs/mujoco.md)
batch_size: 1  # B robots, each in its own arena copy.
arena: obstacles  # 'obstacles' (walled square with boxes) or 'plane'.
arena_size: 10.0  # Inner side of the walled square, m.
n_obstacles: 15  # Number of boxes.
obstacle_seed: 0  # Seed of the obstacle layout.
physics_dt: 0.01  # Physics step, s (0.01 / integer).
solver_iterations: 50  # Constraint solver iterations per physics step.
wheel_friction: 3.0  # Tyre friction coefficient.
body_friction: 0.3  # Capsule friction coefficient.
max_wheel_speed: 12.0  # Wheel speed at |y| = 1, rad/s.
max_wheel_torque: 5.0  # Velocity-motor torque bound, N·m.
efference_weight: 0.0  # Weight of the efference copy in the wiring.
sensor_noise: 0.05  # Noise strength per sensor channel.
noise: white  # 'white' (uniform each step) or 'coloured'.
wiring: true  # False: bare sensors.
lane_spacing: 5.0  # Robot spacing on the plane, m.
lane_offset: 0  # Robot b sits in lane/arena lane_offset + b.
gui: false  # Open the PyBullet GUI (if a display exists).
integrator: null  # MuJoCo only: implicit (null), implicitfast, RK4, Euler.
threads: null  # MuJoCo only: threads stepping the batch's robots (null: one per core of the machine, at most batch_size; 1: the calling thread); results do not depend on it.
