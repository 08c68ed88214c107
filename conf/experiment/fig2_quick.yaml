# @package _global_
# Quick Fig. 2: 2 γ × 2 seeds × 20 s (tests, demos).
defaults:
  - fig2
  - _self_
experiment_name: fig2
duration: 20.0
figure_every: 0.0
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.1
      seed: 1,2
