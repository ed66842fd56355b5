# How the joints are measured (collect and evaluate read it). gaussian: the true q, q̇, q̈ and τ
# plus white Gaussian noise at the plant config's q_noise, qd_noise, qdd_noise and tau_noise, in
# the loop and in the record alike. Left out of every key: the keys are those from before the
# sensing group existed.
name: gaussian
