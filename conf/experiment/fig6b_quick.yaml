# @package _global_
# Quick Fig. 6b: m in {6, 13} × 2 seeds × 20 s.
defaults:
  - fig6b
  - _self_
duration: 20.0
figure_every: 0.0
hydra:
  sweeper:
    params:
      robot.segments: 6,13
      seed: 1,2
