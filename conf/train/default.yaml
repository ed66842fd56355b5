# The train section. Every kind of model reads `model`; each other key belongs to one kind, and
# a kind's train key holds only its own keys (models/<kind>.py train_config). One file, not one
# per kind: `train.model=KIND` is a value, and the train.* overrides users type for the PPLM
# (and the experiments' sizes) must compose whichever kind is chosen (docs/choices.md).
model: pplm          # pplm (the paper's PPLM) | ls (least squares on base inertial parameters plus
                     # per-joint armature, viscous and Coulomb friction; docs/identification.md)
                     # | ls_pplm (ls, then a PPLM on its residual tau - tau_ls)
                     # | ls_consistent (LS with every link's pseudo-inertia PSD, friction >= 0)
                     # | cad (the CAD model alone) | oracle (the plant's inverse dynamics)
n_fits: 3            # independent EM fits per dataset and seed, each evaluated; the table averages them
                     # (measured: the narrowest paired CI per CPU-second, docs/statistics.md)
fit: 0               # which fit this is (0..n_fits-1; fit i > 0 seeds EM from SeedSequence([seed, 501, i]))

# --- model: pplm, the GMM/GMR fit [q, qd, qdd] -> tau (paper Sec. II-B, Eqs. 1-4) -------------
target: paper        # what its GMR learns: paper (the compensated torque tau, the paper's) |
                     # residual (r = tau - M_cad(q) qdd, the CAD model's inverse dynamics removed;
                     # it predicts M_cad(q) qdd + r^, the same tau). ls_pplm's GMR learns tau - tau_ls
n_components: null   # null: C* from Stage 1 (or stage1.c_star when pinned); e.g. 27 overrides
reg_covar: 1.0e-06   # added to covariance diagonals, in the z-scored space
n_init: 1            # EM restarts per fit (select picks one); 1 with n_fits 3: see docs/statistics.md
max_iter: 200
tol: 1.0e-03
em: onepass          # onepass (default) | fast (scikit-learn's iterates to 1e-13) | sklearn; docs/performance.md
standardize: true    # z-score inputs and outputs inside the fit; saved model is in physical units
select: loglik       # loglik | validation: choose among the n_init restarts by likelihood, or by
                     # torque nRMSE on a held-out block of the training trajectory (never the tests)
holdout_s: 20.0      # select=validation: length of that block (s), centred in the trajectory
init: kmeans         # kmeans (the paper's, via fitgmdist's default) | stage1: every training state
                     # starts in the Stage 1 component whose gate is largest at its q, with the
                     # q-block of the initial means at the Stage 1 centres (beyond the paper;
                     # needs n_init 1 and n_fits 1: the start is deterministic)
init_min_count: 120  # init=stage1: a component its gate gives fewer states takes this many nearest
                     # its centre (10 per dimension of [q, qd, qdd, tau] on the 3-DoF arm)
# The EM start with init=kmeans (beyond the paper; docs/choices.md). coarse_stride 1:
# k-means on every row, the paper's. s > 1: the mixture is first fitted to every s-th row, and
# EM on every row starts from it (the same tol and max_iter; all rows are fitted). That needs at
# least coarse_rows_per_parameter rows per free parameter of the mixture in the subsample (the
# paper's size: 22,501 rows, 6.3 per parameter); with fewer, the start is k-means on every row.
coarse_stride: 8
coarse_rows_per_parameter: 5

# --- model: ls, least squares on the base parameters ------------------------------------------
rank_tol: 1.0e-08    # |R_ii| / |R_00| below this in the pivoted QR is a dependent column
n_base_states: 1000  # random states (within the robot limits) whose regressor gives the base set

# --- model: ls_consistent, LS over physically consistent standard parameters (and the ls keys) --
# The weight of the log-det pull toward CAD, relative to the data term |W P theta - y|^2 / |y|^2:
# the largest whose RMSE on the held-out block is within 1 % of the best (docs/identification.md).
consistent_weights: [1.0e-08, 1.0e-07, 1.0e-06, 1.0e-05, 1.0e-04]
consistent_holdout: 0.2  # the middle fraction of the training trajectory held out for that choice
