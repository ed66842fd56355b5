# Tables I and II (paper Sec. IV-C). Formatting options never enter an upstream key.
datasets: [catalyst, spread, ill_centered, chirp, cubic]
cases: [case1, case2]
decimals: 4
figures: true
diagnostics: false  # the support-diagnostics section: beyond the paper, in report=extended
fig6_w_s: [0.0, 0.2, 2.0]   # Fig. 6: the OPCET's w_s sweep (paper: RMSE 0.081, 0.067, 0.144)
n_boot: 2000      # pairs.csv: bootstrap replicates over seeds x references (a check on the t interval)
boot_seed: 0      # the bootstrap's seed space: SeedSequence([boot_seed, 601])
