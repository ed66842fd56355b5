# Tiny sizes for the ablation arm trajectory=catalyst_s2: those of the OPCET it extends.
defaults:
  - tiny_catalyst
  - _self_
