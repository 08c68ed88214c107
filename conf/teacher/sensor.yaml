# A fixed sensor target (null: zeros), mapped into motor space by the agent.
defaults:
  - /schema/teacher@_here_: sensor
  - _self_
target: null
