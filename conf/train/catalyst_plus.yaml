# Switch 3 of CATALYST+ (beyond the paper): the PPLM's EM starts from Stage 1's
# partition (train.init=stage1, docs/catalyst_plus.md). The start is deterministic, so one
# restart and one fit; trajectory=catalyst_plus selects this group for its own train jobs.
defaults:
  - default
  - _self_
init: stage1
n_init: 1
n_fits: 1
select: loglik
