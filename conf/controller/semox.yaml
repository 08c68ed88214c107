# SeMoX (ARMBAND runs of the paper, ROBOTS.md §3): c_init 0.5, eps 0.1, rootE 3, gamma_cont 0.005.
# gamma_teach follows guidance.gamma (γ_S).
defaults:
  - /schema/controller@_here_: semox
  - _self_
c_init: 0.5
eps_c: 0.1
eps_a: 0.1
gamma_cont: 0.005
root_error: 3
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
