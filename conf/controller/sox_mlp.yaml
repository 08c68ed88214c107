# Sox with the MLP forward model (linear part + a small network learning the residual).
defaults:
  - sox_schema
  - /controller/model@model: mlp_schema
  - _self_
init_feedback: 1.0
eps_c: 0.1
eps_a: 0.1
model:
  hidden: 32
