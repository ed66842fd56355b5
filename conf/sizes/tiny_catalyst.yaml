# Tiny OPCET sizes for tests (experiment=tiny, trajectory=catalyst and the OPCETs that extend it).
n_sinu: 8  # with fewer, qdd is nearly linear in q: the tiny PPLM then extrapolates wildly (seen: 312 N m feedforward, divergence)
n_grid: 200
n_starts: 1
max_iter: 30
harmonics_extra: []  # the paper-size high harmonics (90-250) exceed a 4 s horizon's grid
