# @package _global_
# Fig. 2a/b: TWOWHEELED in the obstacle arena, pairwise symmetry teacher, γ swept (5 × 20 min).
# gso-run -m experiment=fig2 ; gso-report multirun/fig2/<date>
# eps_c = eps_a = 0.01, the paper's: with the capsule centred on the axle the robot no longer strands
# on its back, and the coverage rises with gamma within 20 min (gamma 0 / 0.003 / 0.03: 12 / 19 / 23 %,
# 3 seeds, docs/fidelity.md 3f); 0.1 shows the same trend at about half the coverage.
defaults:
  - override /robot: twowheeled
  - override /controller: sox
  - override /teacher: pairwise
experiment_name: fig2
duration: 1200.0
controller:
  eps_c: 0.01
  eps_a: 0.01
teacher:
  threshold: 0.0
hydra:
  sweeper:
    params:
      guidance.gamma: 0,0.001,0.003,0.01,0.03,0.1
      seed: range(1,6)
