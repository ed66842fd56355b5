# The Panda with joints 2, 4 and 6 free and the others held at 0: three parallel pitch axes, the
# paper's dimensionality with published parameters (robots/panda/README.md). Every list below
# counts the seven joints of the files; the pipeline keeps the free joints' entries.
defaults:
  - panda
  - _self_
name: panda_pitch
locked_joints: {1: 0.0, 3: 0.0, 5: 0.0, 7: 0.0}   # joint (1-based) -> held angle, rad
