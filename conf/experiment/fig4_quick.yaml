# @package _global_
# Quick Fig. 4 (a few minutes on 2 cores, docs/reproduction/README.md "Quick variants"): γ_S 0 and
# 0.01 × 3 seeds × 150 s on MuJoCo (about 3.5x PyBullet's rate here). γ_S 0.01 starts within ~40 s
# (0.003 only after 1-2.5 min) and rolls fast; γ_S 0 does not start within 10 min.
# `gso-run experiment=fig4_quick` (one run) is the guided γ_S = 0.01.
defaults:
  - fig4
  - _self_
duration: 150.0
seed: 1
robot:
  engine: mujoco
guidance:
  gamma: 0.01
figure_every: 0.0
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.01
      seed: 1,2,3
