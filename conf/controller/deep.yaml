# Sox's rules with a deep controller (gso_torch.DeepSox, docs/neural.md): an MLPController
# y = tanh(C x + h + W_out phi(x)) that starts as tanh(init_feedback x), and the MLP forward model.
# gamma/teaching follow guidance.gamma.
defaults:
  - /schema/controller@_here_: deep
  - _self_
init_feedback: 1.0
hidden: [32]          # hidden tanh layers of the controller, e.g. [64, 64]
skip: true            # keep the linear path C x
seed: 0               # seed of the controller's initialisation
model_hidden: 32      # hidden width of the MLP forward model
eps_c: 0.1
eps_a: 0.1
damping: 1.0e-5
causeaware: 0.01
extended_model: true
dtype: float64        # or float32
device: cpu           # the agent's torch device, e.g. cuda (docs/running.md)
nonfinite: hold       # NaN/Inf sensor values: hold the last value and count it, or raise
