# Test Case 2 (paper Sec. IV-C): three Fourier-series references within +-1 rad, 10 s each.
name: case2
t_fin: 10.0           # s; 10,001 samples
dt: 0.001             # s
family: fourier
n_references: 3
amplitude: 1.0        # rad
orders: [4, 5, 5]     # harmonics per reference
base_frequencies: [0.1, 0.2, 0.3]   # Hz, distinct; whole periods in 10 s
coefficient_decay: 1.0  # harmonic k drawn with standard deviation k^-decay
kp: ${robot.eval_kp}  # N·m/rad (feedback tau_FB = kp e + kd de/dt, same for every dataset): the arm's
kd: ${robot.eval_kd}  # N·m·s/rad, gains in torque units depend on its inertia (conf/robot)
gain_scale: 1.0       # regime axis g > 0: the loop runs kp g and kd sqrt(g), each joint's damping
                      # ratio kept. Only this evaluation's feedback: collect.kp/kd stay as they are
tag: 202              # seed space: SeedSequence([seed, tag, r]) for reference r = 1..3
split: test          # test | validation: which references (choose settings on validation only)
validation_tag: 252   # seed space of the validation references: SeedSequence([seed, validation_tag, r])
