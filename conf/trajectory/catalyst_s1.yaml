# @package _global_
# Ablation arm S1 of CATALYST+: the paper's CATALYST with switch 1 alone (the
# EM-recoverable Stage 1 of stage1/catalyst_plus.yaml). The trajectory keeps catalyst's name and
# settings; only its Stage 1 differs, so its trajectory is planned on the recoverable centres.
defaults:
  - /trajectory/catalyst@trajectory
  - override /stage1: catalyst_plus
  - _self_
