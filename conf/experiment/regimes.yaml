# @package _global_
# The regime map (beyond the paper; docs/choices.md, "The regime study"): one factor at a time
# around the paper point, the axes of conf/regimes/default.yaml: mismatch scale, payload mass,
# sensing (Gaussian noise or differentiated encoders, the side figure of cutoffs), data budget,
# evaluation gains and another arm. `catalyst reproduce experiment=regimes` builds it into
# report/regimes-<robot>-<key>/; 5 seeds, one EM fit per cell.
report: regimes
seeds: [0, 1, 2, 3, 4]
train:
  n_fits: 1
