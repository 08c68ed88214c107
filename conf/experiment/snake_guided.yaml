# @package _global_
# The catalogue snake guided along its chain (docs/robots.md, "The catalogue: snake and hexapod"):
# SeMoX with the authors' guidingCMC/Snake learning rates and cross-motor coupling along the chain
# (motor i learns from motor i + 1, robot.cmc_shift), γ_S = 0.01, 120 s on MuJoCo.
# `gso-run experiment=snake_guided` is one guided run; the table's sweep is
# `gso-run -m experiment=snake_guided guidance.gamma=0,0.01 seed=1,2,3`.
defaults:
  - override /robot: snake
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: snake_guided
duration: 120.0  # simulated s
seed: 1
robot:
  engine: mujoco
  cmc_shift: 1  # motor i learns from motor (i + 1) mod 13
controller:  # the authors' Snake: epsC 0.02, epsA 0.05, gamma_cont 0.001, rootE 0, cInit 1
  c_init: 1.0
  eps_c: 0.02
  eps_a: 0.05
  gamma_cont: 0.001
  root_error: 0
guidance:
  gamma: 0.01  # γ_S (0: unguided)
teacher:
  permutation: null  # null: the robot's default map (robot.cmc_shift)
  threshold: 0.4  # |y| below which a motor teaches nothing (the authors' 0.4)
  switch_every: null
figure_every: 0.0
