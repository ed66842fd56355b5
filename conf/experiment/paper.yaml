# @package _global_
# The full reproduction at the paper's sizes: the defaults of every group, on 10 seeds.
# Cold on an idle 2-core machine this takes 18 min 52 s (docs/performance.md), inside the speed goal's
# 30-minute budget (EM starts from a fit on every 8th row, train.coarse_stride; SLSQP's BFGS
# from 0.01 I, trajectory.hessian_init).
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
