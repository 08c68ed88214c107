# @package _global_
# Quick Fig. 4: 2 γ_S × 2 seeds × 20 s.
defaults:
  - fig4
  - _self_
duration: 20.0
figure_every: 0.0
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.003
      seed: 1,2
