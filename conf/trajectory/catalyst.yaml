# OPCET (paper Sec. III-2, Algorithm 2): multi-sine trajectory that visits the Stage 1 operating
# points mu_opt, minimising l_m + w_r l_r + w_s l_s (Eq. 8) under hard rate, range and end limits.
name: catalyst
family: opcet
uses_stage1: true       # targets: the q-marginal of Stage 1's psi_opt (dependent joints only)
t_fin: 180.0            # s, horizon (Sec. IV-A: 180,001 samples at 1 kHz); the data-budget axis
dt: 0.001               # s, output sampling T_s
# Design frequencies w_j = 2 pi k_j / t_fin: k = harmonics if non-empty, else
# harmonic_first + harmonic_step * (0 .. n_sinu - 1) followed by harmonics_extra. Integer k make
# the trajectory periodic. The low band (up to 0.33 Hz) carries the tour of the operating points;
# the few high harmonics (0.5-1.4 Hz) let l_s add velocity and acceleration without leaving them.
# The counts are given at the paper's 180 s and scale with t_fin, so the band stays the same in Hz
# at any horizon: per_180s(n, t_fin) = round(n t_fin / 180), at least 1 (config/axes.py); at
# t_fin = 10 s: n_sinu 3, harmonics_extra [5, 7, 9, 11, 14]. A number given here is used as is.
n_sinu: ${per_180s:60,${.t_fin}}
harmonic_first: 1
harmonic_step: 1
harmonics_extra: ${harmonics_per_180s:[90,120,160,200,250],${.t_fin}}
harmonics: []
# Optimisation grid and limit handling.
n_grid: ${per_180s:3600,${.t_fin},16}  # loss samples over one period: 0.05 s apart at any t_fin
n_con: 0                # extra uniform constraint samples (0: only the peaks near a limit)
add_band: 0.05          # exchange: add every output peak within this fraction of a limit
max_rows: 600           # at most this many constraint rows per problem (nearest peaks first)
guard: 10000.0          # penalty on loss-grid limit excess between exchange rounds (0 if feasible)
max_exchange: 5         # extra SLSQP rounds after adding violated peaks
limit_margin: 0.001     # constraints use (1 - margin) of each limit: every sample keeps >= margin/2
q_hard: true            # q_min <= q <= q_max is a hard constraint too (the paper has only l_r)
# Optimiser: SLSQP from n_starts seeded starts, best objective wins.
n_starts: 3             # for the joints with targets
n_starts_free: 1        # for each joint without targets (l_r + l_s only)
max_iter: 500           # SLSQP iterations per round
ftol: 1.0e-6
# SLSQP's BFGS matrix starts each round from hessian_init * I in z; SLSQP's own start is 1, whose
# first steps are far too short here (docs/performance.md, "Stage 2").
hessian_init: 0.01
start: tour             # tour: equal dwell at every target along a short tour; sines: 1/k sines
tour_transit: 0.3       # tour start: fraction of the horizon spent moving between targets
start_fill: 0.9         # starts are scaled to this fraction of the nearest limit
min_reach_fraction: 0.25  # exit 2 if the rate limits cannot reach this fraction of the range
# Eq. 8 weights (paper: w_s = 0.2; the others are this implementation's choice, see README).
lambda_mu: 20.0
lambda_l2: 1.0
lambda_nll: 3.0
lambda_iso: 1.0
lambda_decol: 1.0
w_r: 1.0
w_s: 0.2
eps: 1.0e-6             # varepsilon of Eqs. 9 and 12
eps_iso: 1.0e-6         # epsilon of Eq. 13
# trajectory=ill_centered only: its synthetic targets. Centre uniform in mid +- ill_centre_box *
# half-range, means centre + ill_spread * N(0, I) clipped to the range, covariances ill_sigma^2 I,
# equal weights.
ill_n_targets: 27
ill_centre_box: 0.5
ill_spread: 0.2
ill_sigma: 0.1
ill_joints: []          # 1-based joints that carry the targets; [] = the joints M(q) depends on
# Fig. 3(c) alignment check reported in the summary.
align_n_init: 5
align_max_samples: 20000
seed_offset: 0          # seed space: SeedSequence([seed, seed_offset])
# Measurement only (not a setting): every start is multiplied by 1 + start_jitter * N(0, 1)
# from its own seed stream, one per jitter_draw (bench/within_seed.py).
start_jitter: 0.0
jitter_draw: 0
