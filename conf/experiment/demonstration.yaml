# @package _global_
# Teaching by demonstration (docs/demonstration.md): phase 1, the ring is rolled passively for
# demonstration.duration s along demonstration.direction and its sensors recorded; a cross-sensor
# teaching configuration is derived from their lagged correlations; phase 2, a fresh SeMoX runs
# `duration` s under that teacher with guidance.gamma.
defaults:
  - override /robot: armband
  - override /controller: semox
  - override /teacher: none
experiment_name: demonstration
duration: 180.0
seed: 1
# robot: the ARMBAND's default (13 plates); robot=model robot.file=... pushes a model-file robot
guidance:
  gamma: 0.005
demonstration:
  direction: 1
  duration: 40.0
  torque: 8.0
  servos: holding
  lag: 1
  estimator: circulant
  min_activity: 0.05
  teach_space: sensor
  threshold: 0.0
figure_every: 0.0
