# ill-centred (paper Sec. IV-A.2): the OPCET of catalyst.yaml with Stage 1 omitted. Its targets
# are drawn at random, bunched around one centre (targets.ill_centered_targets, settings ill_*
# in catalyst.yaml), not placed by physics.
defaults:
  - catalyst
  - _self_
name: ill_centered
uses_stage1: false      # targets: ill_centered_targets(q_min, q_max, ill_n_targets, rng, ...)
w_r: 10.0               # stronger pull of the extremes to the bounds: the bunched trajectory
                        # must still span the range of motion (paper Sec. IV-A.2)
seed_offset: 2          # seed space: SeedSequence([seed, seed_offset])
