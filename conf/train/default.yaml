# The PPLM fit, [q, qd, qdd] -> tau (paper Sec. II-B, Eqs. 1-4).
n_components: null   # null: C* from Stage 1 (or stage1.c_star when pinned); e.g. 27 overrides
reg_covar: 1.0e-06   # added to covariance diagonals, in the z-scored space
n_init: 3            # EM restarts; the best log-likelihood wins (see README on fit stability)
max_iter: 200
tol: 1.0e-03
em: onepass          # onepass (default) | fast (scikit-learn's iterates to 1e-13) | sklearn; docs/performance.md
standardize: true    # z-score inputs and outputs inside the fit; saved model is in physical units
