# @package _global_
# Quick Fig. 6a (a few minutes on 2 cores, docs/reproduction/README.md "Quick variants"): l in {0, 13}
# × 3 seeds × 240 s on MuJoCo at 0.0025 s (the figure's engine). l = 13 starts after ~90 s, l <= 8
# not within 5 min. `gso-run experiment=fig6a_quick` (one run) is l = 13.
defaults:
  - fig6a
  - _self_
duration: 240.0
seed: 1
robot:
  engine: mujoco
  physics_dt: 0.0025
figure_every: 0.0
hydra:
  sweeper:
    params:
      teacher.connections: 0,13
      seed: 1,2,3
