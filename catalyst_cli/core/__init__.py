"""Pure numerics: arrays in, arrays out; randomness only through explicit seeds or Generators.

Subpackages by concept: `mixture` (Gaussian densities, EM, GMR), `centres` (Stage 1),
`excitation` (Stage 2's OPCET), `trajectories` (baselines and test references), and `metrics`.
No module here imports mujoco, hydra, pandas, pyarrow or typer.
"""
