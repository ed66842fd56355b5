# @package _global_
# CATALYST+ (beyond the paper): the paper's OPCET (trajectory/catalyst.yaml) with every
# switch of docs/catalyst_plus.md on. Global package, so that choosing this dataset also selects
# its own stage1 and train groups: they reach only the jobs built with trajectory=catalyst_plus
# (every other dataset keeps its keys), and a command-line override still wins over them.
defaults:
  - /trajectory/catalyst@trajectory
  - override /stage1: catalyst_plus   # switch 1: EM-recoverable Stage 1 centres (stage1/catalyst_plus.yaml)
  - override /train: catalyst_plus    # switch 3: train.init=stage1 (train/catalyst_plus.yaml)
  - _self_
trajectory:
  name: catalyst_plus
  # Switch 2, the rate budget: no high harmonics on any joint (catalyst.yaml has [90..250]).
  # The fit floor follows the training rates (joint 1 trains at ~20x the test's qdd) and joint 1's
  # error follows the whole arm's rates, not its own (docs/joint1.md), so the band is cut arm-wide.
  harmonics_extra: []
