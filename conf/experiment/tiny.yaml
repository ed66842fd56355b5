# @package _global_
# Every size shrunk, for tests: the whole pipeline runs in seconds. Family-specific sizes of the
# trajectory group are in conf/sizes/tiny_<trajectory>.yaml.
stage1:
  n_samples: 128
  c_min: 2
  c_max: 4
  n_init: 1
  max_iter: 30
trajectory:
  t_fin: 4.0
evaluate:
  t_fin: 2.0
train:
  n_init: 1
  max_iter: 30
  n_fits: 1          # one fit per cell, whatever the paper-size default (tests count artifacts)
  select: loglik     # the 20 s held-out block of the paper-size default exceeds a 4 s trajectory
  holdout_s: 0.5
seeds: [0]
diagnose:
  figures: false   # per-artifact figures cost seconds each; the report's error overlays remain
