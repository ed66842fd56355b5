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
seeds: [0]
diagnose:
  figures: false   # per-artifact figures cost seconds each; the report's error overlays remain
