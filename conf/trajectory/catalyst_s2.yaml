# @package _global_
# Ablation arm S2 of CATALYST+: the paper's CATALYST with switch 2 alone, the same
# setting as trajectory/catalyst_plus.yaml (no high harmonics on any joint; docs/joint1.md's
# "no high harmonics" arm, whose keys it shares: the trajectory keeps catalyst's name).
defaults:
  - /trajectory/catalyst@trajectory
  - _self_
trajectory:
  harmonics_extra: []
