# No teacher: plain homeokinesis (the agent runs the bare controller).
defaults:
  - none_schema
  - _self_
