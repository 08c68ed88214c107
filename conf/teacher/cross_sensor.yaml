# Cross-sensor teaching: x_i taught by x_pi(i)(t-1); perm null = cross-motor permutation with k.
defaults:
  - /schema/teacher@_here_: cross_sensor
  - _self_
perm: null
k: 1
threshold: 0.0
