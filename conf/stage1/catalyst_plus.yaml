# Switch 1 of CATALYST+ (issue 20, beyond the paper): EM-recoverable Stage 1 centres. The one
# place its setting lives: trajectory=catalyst_plus and the ablation's S1 arm both select this group.
defaults:
  - default
  - _self_
# SWITCH 1: fill in its option when it lands (e.g. `gate_ratio: <kappa>`); until then this group
# equals stage1/default.yaml, and S1 and catalyst_plus use the paper's Stage 1 (same key).
