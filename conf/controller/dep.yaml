# DEP, differential extrinsic plasticity (Der & Martius, PNAS 2015; gso_torch.DEP, docs/dep.md):
# y = tanh(kappa q + h), q = C~ x / |C~ x|, C the inverse model's motor changes M dx correlated
# with the sensor velocities time_dist steps earlier, over tau steps. Defaults: DEP-RL's.
# gamma_teach follows guidance.gamma: the delta rule G += gamma (y^G - y) x^T of a teaching
# matrix beside C; guided ARMBAND runs use guidance.gamma=0.003 (0.03 overrides DEP: docs/dep.md).
defaults:
  - /schema/controller@_here_: dep
  - _self_
kappa: 100.0
tau: 20
time_dist: 5
smoothing: 2.0
bias_rate: 2.0e-5
bias_decay: 1.0e-3
normalisation: independent   # independent, global or none
q_norm: l2                   # l2, max or none
averaging: window            # window or exponential
model_scale: 1.0             # M = model_scale [I 0]: 1 for servo robots (ARMBAND, TWOWHEELED)
device: cpu       # the agent's torch device, e.g. cuda (docs/running.md)
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
