# @package _global_
# Fig. 6b: ARMBAND, k = 1, γ = 0.003, l = m, m = 6 … 40 (20 × 10 min). How the body/servos scale
# with m is the robot's business (conf/robot/armband.yaml, docs/robots.md; the unscaled reference
# ring collapses at m = 40, docs/reproduction/README.md).
defaults:
  - override /robot: armband
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: fig6b
duration: 600.0
guidance:
  gamma: 0.003
teacher:
  k: 1
  connections: null   # l = m
hydra:
  sweeper:
    params:
      robot.segments: 6,8,10,13,16,20,25,30,40
      seed: range(1,21)
