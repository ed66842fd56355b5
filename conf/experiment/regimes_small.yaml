# @package _global_
# The small regime map: mismatch {0, 1, 3, 10}, payload {0.05, 1.0}, the encoder at its one fixed
# cutoff, budget {30, 180} s and gains {0.3, 1}; CATALYST, chirp and Cubic; the PPLM with both
# targets, LS, CAD only and the oracle; 3 seeds, one EM fit per cell.
report: regimes
seeds: [0, 1, 2]
train:
  n_fits: 1
regimes:
  run: [mismatch, payload, sensing, budget, gain]
  axes:
    payload:
      levels: [0.05, 1.0]
    budget:
      levels: [30.0, 180.0]
    gain:
      levels: [0.3, 1.0]
  datasets: [catalyst, chirp, cubic]
  paper_datasets: []
  family: [catalyst]
  models: [pplm, pplm@residual, ls]
