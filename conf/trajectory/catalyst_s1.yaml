# @package _global_
# Ablation arm S1 of CATALYST+ (issue 20): the paper's CATALYST with switch 1 alone (the
# EM-recoverable Stage 1 of stage1/catalyst_plus.yaml). The trajectory keeps catalyst's name and
# settings, so with switch 1 empty this arm shares CATALYST's artifacts (same keys).
defaults:
  - /trajectory/catalyst@trajectory
  - override /stage1: catalyst_plus
  - _self_
