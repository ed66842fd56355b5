# @package _global_
# The Panda with joints 2, 4, 6 free (robot=panda_pitch): experiment=panda's reductions, but
# Stage 1's full sweep C = 5..40 of the paper (three free joints make it as cheap as the paper arm's).
defaults:
  - panda
  - _self_
stage1:
  c_max: 40
  c_grid: null
  refine: 0
