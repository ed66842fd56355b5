# How the joints are measured (collect and evaluate read it). encoder: q quantised to the
# encoder's counts; q̇ and q̈ differentiated from it through a 2nd-order Butterworth low-pass:
# zero-phase (filtfilt) for what is recorded (the training dataset, the evaluation's series and
# its model prediction tau_pred), causal (sample by sample) for what the PD feedback and the CAD
# terms see inside the 1 kHz loop. The plant's Gaussian q/qd/qdd noise is not used.
name: encoder
# 2^19 counts/rev: a 19-bit absolute joint encoder, 0.012 mrad a count (quantisation std 3.5
# µrad). Chosen before any regime run, on Case 2's validation references with the CAD-only
# feedforward at the paper point's gains: the coarsest resolution whose torque error is within
# 25 % of the Gaussian sensing's (2^18: +56 %; 2^14, whose error matches the Gaussian q_noise,
# makes the stiff feedback chatter on the counts: 5.1 N·m against 0.25). docs/choices.md,
# "Encoder sensing".
counts_per_rev: 524288
# Hz, the recorded q̇ and q̈'s zero-phase filter. The study's levels: 10, 20 and 40 Hz (the side
# axis `cutoff`); 20 Hz, import-dataset's dataset_cutoff_hz, is the default and the one the
# summary and the crossover use. Must lie below the loop's Nyquist frequency (500 Hz at 1 kHz).
cutoff_hz: 20.0
# N·m, white torque measurement noise: the plant's own tau_noise, so the torque channel is
# the Gaussian sensing's and only q, q̇, q̈ change between the two.
tau_noise: ${plant.tau_noise}
# Hz or null. The loop's causal filter, where it differs from cutoff_hz (null: the same filter,
# causal in the loop and zero-phase offline). 400 Hz, chosen with the resolution above: the
# paper point's Kd = 30 N·m·s/rad on joint 1's 0.019 kg·m² is a 1600 rad/s velocity loop, which a
# causal filter at 20 Hz drives into a limit cycle at the effort limits (93 % of the steps
# clipped) and which still clips at 100-300 Hz; at 400 Hz, nearly the raw backward difference
# of a stiff drive loop, no step clips. The record keeps the 20 Hz zero-phase filter.
loop_cutoff_hz: 400.0
