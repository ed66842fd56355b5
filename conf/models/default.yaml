# The models table (experiment=extended; docs/identification.md): every learned model
# on every dataset, and the feedforwards that need no data, in evaluate's slot on each plant.
datasets: [catalyst, spread, ill_centered, chirp, cubic, fourier_optimal]
beyond_paper: [fourier_optimal]   # marked "beyond the paper" in the table
# Rows trained on each dataset: a kind (train.model=KIND) or kind@target (with train.target).
models: [pplm, pplm@residual, ls, ls_pplm, ls_consistent]
residual_fits: 1  # EM fits per seed of pplm@residual and ls_pplm (the paper's PPLM: train.n_fits)
# The dataset of each of these rows is picked on the validation references of these plants (the
# lowest torque RMSE in N·m), then read on test against CAD only and LS (picks.csv).
pick: [pplm@residual, ls_pplm]
pick_plants: [realistic]
fixed: [cad, oracle]              # M_cad(q) qdd (the floor) and the plant's own inverse dynamics
plants: [default, realistic]
cases: [case1, case2]
decimals: 4
n_boot: 2000      # pairs.csv: bootstrap replicates over seeds x references
boot_seed: 0      # the bootstrap's seed space: SeedSequence([boot_seed, 601])
