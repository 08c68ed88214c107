# Sox with the MLP forward model (linear part + a small network learning the residual).
defaults:
  - /schema/controller@_here_: sox
  - /schema/controller@model: mlp_model
  - _self_
init_feedback: 1.0
eps_c: 0.1
eps_a: 0.1
device: cpu       # the agent's torch device, e.g. cuda (docs/running.md)
model:
  hidden: 32
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
