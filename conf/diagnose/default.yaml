# Support diagnostics: where the test states lie against the training states.
# A test state is out of support when its nearest training state (coordinates in units of half
# the range of motion and the rate limits) is farther than the `quantile` of the training set's
# own distances to its other contiguous blocks (n_blocks of them; every stride-th row sampled).
n_blocks: 10
stride: 10
quantile: 0.99
slow_qd: 0.3      # rad/s: the "slow" region of the support diagnostics, |qd| < slow_qd and |qdd| < slow_qdd
slow_qdd: 2.0     # rad/s^2
figures: true     # coverage, error and std figures in the artifact
