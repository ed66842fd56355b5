# Switch 1 of CATALYST+ (beyond the paper): EM-recoverable Stage 1 centres. The one
# place its setting lives: trajectory=catalyst_plus and the ablation's S1 arm both select this group.
defaults:
  - default
  - _self_
# kappa = 0.1: the largest value tried whose Stage 2 fresh-EM alignment meets the 0.07 rad goal of docs/catalyst_plus.md
# goal at paper size (0.022 rad on OPCET seeds 0-2), chosen on recoverability alone, never on a
# reference (docs/catalyst_plus.md, "Switch 1").
gate_ratio: 0.1
