# Spread/RoM covering (paper Sec. IV-A.1): the OPCET of catalyst.yaml with every l_m term
# removed, so no bias toward any operating point; l_r and l_s alone spread the data over the
# range of motion.
defaults:
  - catalyst
  - _self_
name: spread
uses_stage1: false      # no targets: Stage 1 is not needed
lambda_mu: 0.0
lambda_l2: 0.0
lambda_nll: 0.0
seed_offset: 1          # seed space: SeedSequence([seed, seed_offset])
