# Test Case 1 (paper Sec. IV-C): three cubic references within +-0.5 rad, 10 s each.
name: case1
t_fin: 10.0           # s; 10,001 samples
dt: 0.001             # s
family: cubic
n_references: 3
amplitude: 0.5        # rad
n_waypoints: 8        # including the rest points at both ends (about 1.4 s per segment)
spacing_power: 0.5
kp: ${robot.eval_kp}  # N·m/rad (feedback tau_FB = kp e + kd de/dt, same for every dataset): the arm's
kd: ${robot.eval_kd}  # N·m·s/rad, gains in torque units depend on its inertia (conf/robot)
gain_scale: 1.0       # regime axis g > 0: the loop runs kp g and kd sqrt(g), each joint's damping
                      # ratio kept. Only this evaluation's feedback: collect.kp/kd stay as they are
tag: 201              # seed space: SeedSequence([seed, tag, r]) for reference r = 1..3
split: test          # test | validation: which references (choose settings on validation only)
validation_tag: 251   # seed space of the validation references: SeedSequence([seed, validation_tag, r])
