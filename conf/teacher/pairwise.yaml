# Pairwise symmetry teacher (TWOWHEELED, Fig. 2: pi = (1, 0)).
defaults:
  - /schema/teacher@_here_: pairwise
  - _self_
threshold: 0.0
