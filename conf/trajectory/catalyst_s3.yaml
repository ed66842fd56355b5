# @package _global_
# Ablation arm S3 of CATALYST+: the paper's CATALYST with switch 3 alone (the Stage 1
# EM start of train/catalyst_plus.yaml). Its trajectory and data are CATALYST's (same keys).
defaults:
  - /trajectory/catalyst@trajectory
  - override /train: catalyst_plus
  - _self_
