# Cross-motor coupling (ARMBAND, Figs. 4-6): pi(i) = (i + k + floor(m/2)) mod m.
defaults:
  - /schema/teacher@_here_: cross_motor
  - _self_
k: 1                 # -1, 0, 1 (1 = forward)
connections: null    # l cross-motor connections, equally spaced; null = all m
switch_every: null   # control steps between switches through k_sequence (Fig. 5: 30000 = 5 min)
k_sequence: [0, 1]
threshold: 0.4
permutation: null  # explicit map [pi(0), ..., pi(m-1)]: motor i is taught by motor pi(i); null = the robot's default (ARMBAND: the ring formula with k; robot=model: copy the neighbour, pi(i) = (i + 1) mod m)
