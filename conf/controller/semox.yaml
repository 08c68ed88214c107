# SeMoX (ARMBAND runs of the paper, docs/robots.md): eps 0.1, rootE 3, gamma_cont 0.005; c_init 0.5,
# the reference's own. With the reference's unclipped sensors (robot.clip_sensors false) guided runs
# at gamma_S = 0.003 start after 74-131 s (reference 57-125 s) and unguided ones do not start within
# minutes (docs/fidelity.md section 4). gamma_teach follows guidance.gamma (γ_S).
defaults:
  - /schema/controller@_here_: semox
  - _self_
c_init: 0.5
eps_c: 0.1
eps_a: 0.1
gamma_cont: 0.005
root_error: 3
device: cpu       # the agent's torch device, e.g. cuda (docs/running.md)
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
