# A given motor signal (a sine per motor) as the teaching target.
defaults:
  - /schema/teacher@_here_: motor_signal
  - _self_
amplitude: 0.8
frequency: 0.5   # Hz
phase: 0.0
