# @package _global_
# Fig. 6a: ARMBAND m = 13, k = 1, γ = 0.003, l = 0 … 13 cross-motor connections (20 × 10 min).
defaults:
  - override /robot: armband
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: fig6a
duration: 600.0
robot:
  segments: 13
guidance:
  gamma: 0.003
teacher:
  k: 1
hydra:
  sweeper:
    params:
      teacher.connections: range(0,14)
      seed: range(1,21)
