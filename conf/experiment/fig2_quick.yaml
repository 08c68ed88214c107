# @package _global_
# Quick Fig. 2 (a few minutes on 2 cores, docs/reproduction/README.md "Quick variants"): γ 0 and 0.03 ×
# 3 seeds × 10 min on PyBullet (the figure's engine). Coverage rises with γ within minutes;
# `gso-run experiment=fig2_quick` (one run) is the guided γ = 0.03.
defaults:
  - fig2
  - _self_
experiment_name: fig2
duration: 600.0
seed: 1
guidance:
  gamma: 0.03
figure_every: 0.0
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.03
      seed: 1,2,3
