# @package _global_
# Quick Fig. 6b (a few minutes on 2 cores, docs/reproduction/README.md "Quick variants"): m in {6, 16}
# × 2 seeds × 120 s on MuJoCo at 0.0025 s (the figure's engine). m = 16 starts after ~60 s and
# rolls, m = 6 not within 6 min. `gso-run experiment=fig6b_quick` (one run) is m = 16.
defaults:
  - fig6b
  - _self_
duration: 120.0
seed: 1
robot:
  engine: mujoco
  physics_dt: 0.0025
  segments: 16
figure_every: 0.0
hydra:
  sweeper:
    params:
      robot.segments: 6,16
      seed: 1,2
