# The regime study (report=regimes, experiment=regimes; stages/regimes.py): one factor at a time
# around the paper point. Each axis sets one override per level; the paper point is the base
# configuration itself, built once with no axis override and shared by every axis (the same
# keys). `run` picks the axes and their order; every axis spells every field.
#   key:       the override of a level (`key=level`), a config key or a group (sensing, robot)
#   levels:    in the order the crossover reads them; numbers must increase
#   paper:     the level at the paper point (must be what the base configuration sets); null for
#              a side axis that does not pass through it
#   overrides: a level (as written) -> the overrides it stands for, instead of `key=level`
#   fixed:     overrides of every level of the axis
#   datasets:  the axis's datasets; null: `datasets` below
#   side:      true: a CSV and a figure only (no crossover, verdict tables or summary)
#   spacing:   value (levels at their values on the figure's x axis) | even (evenly spaced)
#   notes:     optional, a level (as written) -> a short name printed beside it in the tables
run: [mismatch, payload, sensing, cutoff, budget, gain, dof]
axes:
  mismatch:
    key: plant.mismatch_scale
    levels: [0, 1, 3, 10]
    paper: 1
    overrides: {}
    fixed: []
    datasets: null
    side: false
    spacing: value
  payload:
    key: plant.payload_mass
    levels: [0.0, 0.05, 0.25, 0.5, 1.0]
    paper: 0.05
    overrides: {}
    fixed: []
    datasets: null
    side: false
    spacing: value
  sensing:   # the encoder at its config's own cutoff: fixed before any run (the summary's)
    key: sensing
    levels: [gaussian, encoder]
    paper: gaussian
    overrides: {encoder: [sensing=encoder]}
    fixed: []
    datasets: null
    side: false
    spacing: even
  cutoff:    # the encoder's other cutoffs: the side figure
    key: sensing.cutoff_hz
    levels: [10.0, 20.0, 40.0]
    paper: null
    overrides: {}
    fixed: [sensing=encoder]
    datasets: null
    side: true
    spacing: value
  budget:
    key: trajectory.t_fin
    levels: [10.0, 30.0, 90.0, 180.0]
    paper: 180.0
    overrides: {}
    fixed: []
    datasets: null
    side: false
    spacing: value
  gain:      # evaluate only: collection's gains are held (collect.kp, collect.kd)
    key: evaluate.gain_scale
    # 0.0061 is g_paper: the largest g at which the CAD-only feedforward's Case 2 validation
    # tracking nRMSE reaches the paper's 0.14, a diverged run counting as reaching; it is the
    # edge of stability (python -m bench.g_paper; docs/choices.md)
    levels: [0.0061, 0.1, 0.3, 1.0]
    paper: 1.0
    notes: {"0.0061": g_paper}
    overrides: {}
    fixed: []
    datasets: null
    side: false
    spacing: value
  dof:       # another arm at the paper point
    key: robot
    levels: [yaw_pitch_pitch, panda_pitch]
    paper: yaw_pitch_pitch
    overrides: {}
    fixed: []
    datasets: null
    side: false
    spacing: even
datasets: [catalyst, catalyst_plus, chirp, cubic]   # on every level of every axis
paper_datasets: [spread, ill_centered, fourier_optimal]   # at the paper point only
family: [catalyst, catalyst_plus]   # physics-guided data: is it separated from the best design?
# Learned rows (kind or kind@target, as models.models), each trained on every dataset; the fixed
# feedforwards once per regime point (cad is what the crossover is read against).
models: [pplm, pplm@residual, ls, ls_pplm]
fixed: [cad, oracle]
cases: [case1, case2]
decimals: 4
