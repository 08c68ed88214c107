# A fixed sensor target (null: zeros), mapped into motor space by the agent.
defaults:
  - sensor_schema
  - _self_
target: null
