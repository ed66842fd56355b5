# @package _global_
# The full reproduction at the paper's sizes: the defaults of every group, on 5 seeds.
# Issue 17 asks for 10 seeds once issue 15 (speed) brings them inside the time budget; at 3 seeds
# the reproduction took about 31 min on 2 cores, so 10 would take over 100 min: 5 for now.
seeds: [0, 1, 2, 3, 4]
