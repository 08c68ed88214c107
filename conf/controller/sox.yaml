# Sox (homeokinesis with the extended linear forward model). gamma/teaching follow guidance.gamma.
defaults:
  - /schema/controller@_here_: sox
  - _self_
init_feedback: 1.0
eps_c: 0.1
eps_a: 0.1
damping: 1.0e-5
causeaware: 0.01
extended_model: true
device: cpu       # the agent's torch device, e.g. cuda (docs/running.md)
nonfinite: hold   # NaN/Inf sensor values: hold the last value and count it, or raise
