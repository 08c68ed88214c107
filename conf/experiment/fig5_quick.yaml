# @package _global_
# Quick Fig. 5 (a few minutes on 2 cores, docs/reproduction/README.md "Quick variants"): k switched
# every 60 s (6000 control steps), γ_S 0 and 0.01 × 2 seeds × 180 s on MuJoCo. At γ_S 0.01 the ring
# starts within ~40 s and follows each switch within ~25 s; at 0 it does not move.
# `gso-run experiment=fig5_quick` (one run) is the guided γ_S = 0.01.
defaults:
  - fig5
  - _self_
duration: 180.0
seed: 1
robot:
  engine: mujoco
guidance:
  gamma: 0.01
figure_every: 0.0
teacher:
  switch_every: 6000
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.01
      seed: 1,2
