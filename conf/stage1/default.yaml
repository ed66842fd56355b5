# Stage 1 (paper Algorithm 1, Sec. III-1): sample q over the RoM, compute M^CAD(q), fit a GMM over
# [q, vec_u M] for every C in [c_min, c_max] by EM + minimisation of Eq. 7, pick C* by AIC.
# Sobol' points over the RoM box (a power of two keeps Sobol' balanced). 1024 is a 32 x 32
# equivalent on a 2-D range: the held-out RMSE stays within 2-4x of the training RMSE, and the
# default sweep stays well inside two minutes on two cores. A higher-DoF range needs more.
n_samples: 1024
sampler: sobol       # sobol (scrambled) | lhs (Latin hypercube)
seed: 0              # sampler and EM initialisation (one SeedSequence child per C)
c_min: 5             # paper Fig. 5 sweeps C = 5..40
c_max: 40
c_star: null         # null: C* = argmin AIC(C); an int pins C* instead
# A cheaper search than the sweep over every C (for 7-DoF arms where it costs hours):
# fit only the C of c_grid, then every C within `refine` of the best AIC so far, until that
# neighbourhood is fitted. Each C keeps its full-sweep seed, so each fit equals the sweep's; AIC
# is known on fewer C (a minimum between grid points is found only if the grid's AIC points to it).
c_grid: null         # null: every C in [c_min, c_max] (the paper); e.g. [5, 10, 20, 40]
refine: 0            # half-width of the refinement around the best C (needs c_grid)
# Which likelihood L enters AIC = 2 N_param - 2 log L (the paper leaves it open). regression: the
# Gaussian likelihood of the Eq. 7 residuals (one pooled ML variance); the paper scores "the fit to
# the above cost", and this is the likelihood whose maximiser is the Eq. 7 minimiser. joint: the
# mixture's log-density of [q, vec_u M]; it mostly scores how well the gates model the density of
# the q samples, which Algorithm 1 never optimises (a failed fit with 1e8 times the e of its
# neighbours once had the best joint AIC). On noise-free CAD data either may keep falling to c_max.
aic: regression      # regression | joint
n_init: 3            # EM restarts for the initialisation (best EM log-likelihood wins)
l_tol: 1.0e-04       # stop the minimisation when e improves by less than this, relatively
max_iter: 300        # cap on Levenberg-Marquardt iterations per C
reg_covar: 1.0e-06   # EM diagonal loading and residual-covariance floor, in z-scored units
constant_rtol: 1.0e-09  # an entry of vec_u M whose range is below this times max|M| is dropped
# Beyond the paper (switch 1). null: Eq. 7 as the paper states it. kappa > 0: every gate's
# standard deviations (z-scored q) stay below kappa times its centre's distance to the nearest
# other centre, no two centres closer than std_min / kappa, and the weights equal, so that EM on
# data placed like psi_opt's q-marginal can recover its centres. 0.1 is the value chosen by that
# criterion at paper size (docs/catalyst_plus.md, "Switch 1").
gate_ratio: null
