# SeMoX (ARMBAND runs of the paper, docs/robots.md): eps 0.1, rootE 3, gamma_cont 0.005; c_init in
# the paper's range 0.5-1.2. Calibrated for our PyBullet ring (docs/reproduction/README.md): at 0.5
# and 0.7 no run started within 3-5 min even with guidance (C grows by ~0.002/s); at 1.0 a guided run
# rolls within 10 s (as docs/robots.md reports); at 0.85 gamma_S = 0.003 starts after 1.5-2 min in the direction
# k says while gamma = 0 stays still, as in the reference simulation.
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
