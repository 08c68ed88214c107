# @package _global_
# The catalogue hexapod guided between its legs (docs/robots.md, "The catalogue: snake and
# hexapod"): SeMoX with the authors' guidingCMC/Hexapod settings and the tripod cross-motor map
# (motor j of each leg learns from motor j of the next leg of its tripod), γ_S = 0.01, 120 s on
# MuJoCo. `gso-run experiment=hexapod_guided` is one guided run; the table's sweep is
# `gso-run -m experiment=hexapod_guided guidance.gamma=0,0.01 seed=1,2,3`.
defaults:
  - override /robot: hexapod
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: hexapod_guided
duration: 120.0  # simulated s
seed: 1
robot:
  engine: mujoco
controller:  # the authors' Hexapod: epsC 0.1, epsA 0.1, gamma_cont 0.005, rootE 3, cInit 0.99
  c_init: 0.99
  eps_c: 0.1
  eps_a: 0.1
  gamma_cont: 0.005
  root_error: 3
guidance:
  gamma: 0.01  # γ_S (0: unguided)
teacher:
  permutation: null  # null: the robot's default map (the tripod cycles)
  threshold: 0.4  # |y| below which a motor teaches nothing (the authors' 0.4)
  switch_every: null
figure_every: 0.0
