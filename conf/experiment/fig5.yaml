# @package _global_
# Fig. 5a/b: ARMBAND m = 13, k switched 0 <-> 1 every 5 min (30000 control steps), γ_S swept.
# Fig. 5b (10-s sliding mean with D, γ_S = 0.003) is drawn from seeds 1-3 of this sweep.
defaults:
  - override /robot: armband
  - override /controller: semox
  - override /teacher: cross_motor
experiment_name: fig5
duration: 1800.0
robot:
  segments: 13
teacher:
  k: 0
  switch_every: 30000
  k_sequence: [0, 1]
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.0003,0.001,0.002,0.003,0.005,0.01,0.03
      seed: range(1,6)
