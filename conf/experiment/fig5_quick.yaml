# @package _global_
# Quick Fig. 5: k switched every 5 s, 2 γ_S × 2 seeds × 20 s.
defaults:
  - fig5
  - _self_
duration: 20.0
figure_every: 0.0
teacher:
  switch_every: 500
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.003
      seed: 1,2
