# The PPLM fit, [q, qd, qdd] -> tau (paper Sec. II-B, Eqs. 1-4).
n_components: null   # null: C* from Stage 1 (or stage1.c_star when pinned); e.g. 27 overrides
reg_covar: 1.0e-06   # added to covariance diagonals, in the z-scored space
n_init: 3            # EM restarts; the best log-likelihood wins (see README on fit stability)
max_iter: 200
tol: 1.0e-03
em: fast             # fast | sklearn (scikit-learn's GaussianMixture; same iterates)
standardize: true    # z-score inputs and outputs inside the fit; saved model is in physical units
model: pplm          # pplm (the paper's PPLM) | ls (least squares on base inertial parameters plus
                     # per-joint armature, viscous and Coulomb friction; docs/identification.md)
rank_tol: 1.0e-08    # ls: |R_ii| / |R_00| below this in the pivoted QR is a dependent column
n_base_states: 1000  # ls: random states (within the robot limits) whose regressor gives the base set
