# Tiny OPCET sizes for tests (experiment=tiny, trajectory=spread).
n_sinu: 4
n_grid: 200
n_starts: 1
max_iter: 30
harmonics_extra: []  # the paper-size high harmonics (90-250) exceed a 4 s horizon's grid
