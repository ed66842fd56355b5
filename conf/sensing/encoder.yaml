# How the joints are measured (collect and evaluate read it). encoder: q quantised to the
# encoder's counts; q̇ and q̈ differentiated from it through a 2nd-order Butterworth low-pass:
# zero-phase (filtfilt) for what is recorded (the training dataset, the evaluation's series and
# its model prediction tau_pred), causal (sample by sample) for what the PD feedback and the CAD
# terms see inside the 1 kHz loop. The plant's Gaussian q/qd/qdd noise is not used.
name: encoder
# 2^14 counts/rev: a 14-bit absolute joint encoder (e.g. the magnetic AS5047/AS5048 class), the
# low end of what a joint-side encoder gives, 0.38 mrad a count. Its quantisation error,
# uniform over a count, has a standard deviation of 0.38 / sqrt(12) = 0.11 mrad: the Gaussian
# plant's q_noise (0.1 mrad), so the two sensings differ in how q̇ and q̈ are obtained, not in q.
counts_per_rev: 16384
# Hz. The study's levels: 5, 10 and 20 Hz (and 40 Hz, past which quantisation dominates q̈);
# 20 Hz, import-dataset's dataset_cutoff_hz, is the default and the one the summary and the
# crossover use. Must lie below the loop's Nyquist frequency (500 Hz at 1 kHz).
cutoff_hz: 20.0
# N·m, white torque measurement noise: the plant's own tau_noise, so the torque channel is
# the Gaussian sensing's and only q, q̇, q̈ change between the two.
tau_noise: ${plant.tau_noise}
# Hz or null. The loop's causal filter, if it is to differ from cutoff_hz (null: the same
# filter, causal in the loop and zero-phase offline). Stiff torque-unit feedback needs it: the
# yaw_pitch_pitch arm's evaluate.kd = 30 N·m·s/rad on joint 1's 0.019 kg·m² at rest is a 1600
# rad/s velocity loop, which a 20 Hz causal filter's lag drives into a limit cycle at the effort
# limits (docs/choices.md, "Encoder sensing").
loop_cutoff_hz: null
