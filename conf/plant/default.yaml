# The simulated "true" plant: robot MJCF + a mild mismatch against the CAD model, so that the
# compensated torque holds M(q)qdd plus a residual N(q, qd, qdd) for the PPLM to capture (Eq. 6).
# Per-joint entries: a scalar (every joint) or a list with one value per joint.
substeps: 2              # physics steps per 1 ms control step (physics at 0.5 ms)
integrator: rk4          # rk4 | implicitfast | implicit | euler. On a 5 s test motion rk4 at 0.5 ms
                         # stays within 1e-6 rad of rk4 at 1/32 ms; implicitfast at 0.25 ms: 2e-4 rad
damping: 0.05            # N*m*s/rad viscous joint friction (0.15 N*m at 3 rad/s)
frictionloss: 0.05       # N*m Coulomb friction (MuJoCo frictionloss, a soft dry-friction constraint)
armature: 0.005          # kg*m^2 reflected rotor inertia, not in the CAD model (M11 ranges 0.019-1.26)
mass_scale: 1.02         # every link 2 % heavier than CAD (cables, fasteners); inertia scaled alike
com_offset: [0.0, 0.0, 0.002]  # m, each link's COM 2 mm further out along the link than CAD
payload_mass: 0.05       # kg tool at the end-effector site "ee", unknown to the CAD model
payload_radius: 0.03     # m, solid sphere
payload_com: [0.0, 0.0, 0.02]  # m from the ee site, site frame
q_noise: 1.0e-4          # rad, encoder-level position noise
qd_noise: 2.0e-3         # rad/s, filtered-velocity noise
qdd_noise: 0.05          # rad/s^2, acceleration-estimate noise
tau_noise: 0.01          # N*m, torque measurement noise
# The regime axis of the mismatch (applied when the config is composed, then left out of every
# key): mass_scale becomes 1 + s (mass_scale - 1); com_offset, armature, damping, frictionloss and
# payload_mass are multiplied by s; the noise is untouched. 1: this plant; 0: the CAD model's
# rigid body with this plant's noise. plant=exact and plant=realistic refuse it (exit 2).
mismatch_scale: 1.0
