# @package _global_
# The demo (`make run`): ARMBAND m = 13, SeMoX + cross-motor coupling k = 1, γ_S = 0.003, 4 min (it starts rolling after 1.5-2 min).
defaults:
  - override /robot: armband
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: demo
duration: 240.0
seed: 1
robot:
  segments: 13
guidance:
  gamma: 0.003
teacher:
  k: 1
figure_every: 30.0
