# SeMoX (ARMBAND runs of the paper, docs/robots.md): eps 0.1, rootE 3, gamma_cont 0.005; c_init in
# the paper's range 0.5-1.2. 0.85, not the reference's 0.5 (docs/fidelity.md): at 0.5 two of three
# guided runs (gamma_S = 0.01, PyBullet) did not start within 3 min; at 0.85 guided runs roll the way k
# says from the first seconds (the reference starts after 30-43 s at 0.5).
# gamma_teach follows guidance.gamma (γ_S).
defaults:
  - /schema/controller@_here_: semox
  - _self_
c_init: 0.85
eps_c: 0.1
eps_a: 0.1
gamma_cont: 0.005
root_error: 3
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
