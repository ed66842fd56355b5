# Beyond the paper: a Swevers-type finite Fourier series optimised for the base
# regressor of train.model=ls (objective: -log det of the information matrix W_b' W_b / n; the
# condition number is reported). The OPCET's harmonic basis, rest-to-rest null space and limit
# handling; the same limits, end conditions and 180 s at 1 kHz as every training trajectory.
name: fourier_optimal
family: fourier_optimal
uses_stage1: false
t_fin: 180.0            # s
dt: 0.001               # s
tag: 106                # seed space: SeedSequence([seed, tag])
# Harmonics k of w = 2 pi k / t_fin, given in Hz: a 10 s period (0.1 Hz fundamental) repeated
# t_fin / 10 times, five harmonics up to 0.5 Hz, as in Swevers et al. 1997 (their choice). At
# 180 s: k = [18, 36, 54, 72, 90]. t_fin must be a multiple of 10 s (else exit 2).
harmonics: ${hz_harmonics:[0.1,0.2,0.3,0.4,0.5],${.t_fin}}
n_grid: ${per_180s:900,${.t_fin},16}  # loss samples over the horizon (0.2 s apart: 50 per period)
add_band: 0.05          # constraint exchange as the OPCET (conf/trajectory/catalyst.yaml)
max_rows: 600
guard: 10000.0
max_exchange: 5
limit_margin: 0.001
n_starts: 2             # seeded random-phase starts; the largest log det wins
max_iter: 200           # SLSQP iterations per round
ftol: 1.0e-06
start_fill: 0.9
min_reach_fraction: 0.25
rank_tol: 1.0e-08       # base set as train.model=ls (same random states, seed tag 503)
n_base_states: 1000
