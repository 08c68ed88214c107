# Pairwise symmetry teacher (TWOWHEELED, Fig. 2: pi = (1, 0)).
defaults:
  - pairwise_schema
  - _self_
threshold: 0.0
