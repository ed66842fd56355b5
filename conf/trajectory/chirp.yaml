# Tukey-windowed chirp baseline (paper Sec. IV-A.3). Built without Stage 1.
name: chirp
family: chirp
uses_stage1: false
t_fin: 180.0          # s; 180,001 samples at dt
dt: 0.001             # s
tag: 101              # seed space: SeedSequence([seed, tag])
f0: 0.05              # Hz, start of the sweep (in Hz: the same at any t_fin)
f1: 0.3               # Hz, end of the sweep (nudged per joint, by under ~1/t_fin Hz, so the chirp ends at a zero)
method: linear        # scipy.signal.chirp method
tukey_alpha: 0.1      # fraction of the horizon in the two cosine tapers
amplitude_fraction: 0.95  # peak |q| as a fraction of each joint's half range
band_jitter: 0.3      # per-joint f0, f1 multiplied by factors in [1 - j, 1 + j], stratified over joints
