# @package _global_
# The Franka Panda at paper-like sizes inside its speed budgets (cold, 3 seeds, 2 cores):
# `catalyst reproduce robot=panda experiment=panda` (60 min) and `robot=panda_pitch
# experiment=panda_pitch` (10 min). Horizons, references, OPCET and EM settings are the paper's;
# what is reduced, and what it costs, is in docs/panda.md.
seeds: [0, 1, 2]
stage1:
  # Seven joints: M depends on six, so a fit lives in 33 dimensions and C = 40 alone costs
  # ~10 CPU-min; the coarse grid with refinement fits 4-8 C instead of 36 (docs/panda.md).
  c_max: 30
  c_grid: [5, 10, 20, 30]
  refine: 2
table:
  fig6_w_s: [0.2]    # Fig. 6's w_s sweep off: 0.2 is the CATALYST trajectory itself (no extra OPCET)
  # The support diagnostics stay off (the paper report's default): on 7 joints a
  # nearest-neighbour search in 21 dimensions over 180,001 training states costs ~130 CPU-s per
  # dataset, case and seed (30 of them: more than half the budget).
  diagnostics: false
