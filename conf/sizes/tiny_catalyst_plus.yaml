# Tiny sizes for trajectory=catalyst_plus: those of the OPCET it extends.
defaults:
  - tiny_catalyst
  - _self_
