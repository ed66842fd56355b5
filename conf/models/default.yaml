# The models table (experiment=extended; docs/identification.md): every learned model
# on every dataset, and the feedforwards that need no data, in evaluate's slot on each plant.
datasets: [catalyst, spread, ill_centered, chirp, cubic, fourier_optimal]
beyond_paper: [fourier_optimal]   # marked "beyond the paper" in the table
models: [pplm, ls, ls_pplm, ls_consistent]  # trained on each dataset (train.model=...)
fixed: [cad, oracle]              # M_cad(q) qdd (the floor) and the plant's own inverse dynamics
plants: [default, realistic]
cases: [case1, case2]
decimals: 4
n_boot: 2000      # pairs.csv: bootstrap replicates over seeds x references
boot_seed: 0      # the bootstrap's seed space: SeedSequence([boot_seed, 601])
