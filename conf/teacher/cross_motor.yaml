# Cross-motor coupling (ARMBAND, Figs. 4-6): pi(i) = (i + k + floor(m/2)) mod m.
defaults:
  - /schema/teacher@_here_: cross_motor
  - _self_
k: 1                 # -1, 0, 1 (1 = forward)
connections: null    # l cross-motor connections, equally spaced; null = all m
switch_every: null   # control steps between switches through k_sequence (Fig. 5: 30000 = 5 min)
k_sequence: [0, 1]
threshold: 0.4
