# Tiny sizes for trajectory=spread: those of the OPCET it extends.
defaults:
  - tiny_catalyst
  - _self_
