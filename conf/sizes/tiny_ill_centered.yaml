# Tiny sizes for trajectory=ill_centered: those of the OPCET it extends.
defaults:
  - tiny_catalyst
  - _self_
