# @package _global_
# Quick Fig. 6a: l in {0, 13} × 2 seeds × 20 s.
defaults:
  - fig6a
  - _self_
duration: 20.0
figure_every: 0.0
hydra:
  sweeper:
    params:
      teacher.connections: 0,13
      seed: 1,2
