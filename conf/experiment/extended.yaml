# @package _global_
# The extended report (issue 19, beyond the paper): the models table of conf/models/default.yaml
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
report: extended
seeds: [0, 1, 2, 3]
