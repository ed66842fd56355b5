# Tiny fourier_optimal for tests (experiment=tiny, trajectory=fourier_optimal): a 4 s horizon.
harmonics: [1, 2, 3, 4]
n_grid: 200
n_starts: 1
max_iter: 30
n_base_states: 200
