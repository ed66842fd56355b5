# @package _global_
# The Panda with joints 2, 4, 6 free (robot=panda_pitch): experiment=panda's reductions, but
# Stage 1's full sweep C = 5..40 of the paper (three free joints make it as cheap as the paper
# arm's), and one EM fit per cell instead of 3: the budget is 10 min, and 45 fits at about 17 CPU-s
# each would take 750 of its 1,200 CPU-s (docs/panda.md).
defaults:
  - panda
  - _self_
stage1:
  c_max: 40
  c_grid: null
  refine: 0
train:
  n_fits: 1          # the seeds still give the spread (docs/statistics.md)
