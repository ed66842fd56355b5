# @package _global_
# The extended report (beyond the paper): the models table of conf/models/default.yaml
# (PPLM and LS on six datasets, CAD only and oracle) on plant=default and plant=realistic, at the
# paper's sizes with train.n_fits = 3. `catalyst reproduce experiment=extended` builds it into
# report/extended-<robot>-<key>/; the paper's report is untouched.
#
# Seeds: a cold run must fit 60 min on 2 cores. From the paper run's measured build times (3 seeds
# x 3 fits: stage2 596 s, train 750 s, collect ~75 s, the rest ~180 s; 2,027 s of builds in
# 17 min 52 s, i.e. 1.9 builds in parallel) one seed here costs about 1,170 s of builds: stage2
# ~310 s (five paper trajectories ~35 s each, fourier_optimal 133 s; shared by both plants),
# PPLM training 2 plants x 6 datasets x 3 fits x ~17 s = ~600 s, LS training ~60 s, collect
# ~60 s, 104 evaluations ~140 s. 4 seeds: ~4,740 s of builds, ~42 min on 2 cores; 5 would be
# ~52 min, too close to the budget for a loaded machine. The paper run's artifacts on
# plant=default are shared (same keys), so after `make reproduce-tables` less is left to build.
# Measured since (with CATALYST+ and the ablation arms below): 56 min 47 s cold on the idle 2-core
# machine, 6,473 s of builds (docs/performance.md), with the k-means EM start; with the coarse
# start (train.coarse_stride) 38 min 52 s, 4,375 s of builds; with SLSQP's BFGS from 0.01 I in the
# OPCETs (trajectory.hessian_init) 38 min 53 s, 4,374 s of builds.
report: extended
seeds: [0, 1, 2, 3]
# CATALYST+ (beyond the paper; docs/catalyst_plus.md): the row trajectory=catalyst_plus,
# and the ablation arms (report/ablation.py): S1, S2, S3 each alone on top of CATALYST. Each arm
# is a trajectory config (conf/trajectory/catalyst_s<n>.yaml) selecting its switch's groups, so
# the graph builds it like any dataset and it shares CATALYST's artifacts wherever it equals it.
# catalyst stays first: the fixed models and the pairs' first baseline use it.
models:
  datasets: [catalyst, catalyst_plus, spread, ill_centered, chirp, cubic, fourier_optimal,
             catalyst_s1, catalyst_s2, catalyst_s3]
  beyond_paper: [catalyst_plus, fourier_optimal, catalyst_s1, catalyst_s2, catalyst_s3]
