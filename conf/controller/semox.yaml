# SeMoX (ARMBAND runs of the paper, docs/robots.md): eps 0.1, rootE 3, gamma_cont 0.005; c_init in
# the paper's range 0.5-1.2. 0.7, not the reference's 0.5 (docs/fidelity.md section 4): at 0.5 two of
# three guided runs (gamma_S = 0.01, PyBullet) did not start within 3 min; at 0.7 guided runs at
# gamma_S = 0.003 start after 27-117 s (reference 57-125 s), where 0.85 rolled from the first seconds.
# gamma_teach follows guidance.gamma (γ_S).
defaults:
  - /schema/controller@_here_: semox
  - _self_
c_init: 0.7
eps_c: 0.1
eps_a: 0.1
gamma_cont: 0.005
root_error: 3
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
