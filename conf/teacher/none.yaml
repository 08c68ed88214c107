# No teacher: plain homeokinesis (the agent runs the bare controller).
defaults:
  - /schema/teacher@_here_: none
  - _self_
