# @package _global_
# Fig. 4a/b: ARMBAND m = 13, SeMoX + cross-motor coupling with fixed k = 1, γ_S swept (5 × 30 min).
# Fig. 4b (1-min sliding mean of v, γ_S = 0.003) is drawn from seeds 1-3 of this sweep.
defaults:
  - override /robot: armband
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: fig4
duration: 1800.0
robot:
  segments: 13
teacher:
  k: 1
  switch_every: null
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.0003,0.001,0.002,0.003,0.005,0.01,0.03
      seed: range(1,6)
