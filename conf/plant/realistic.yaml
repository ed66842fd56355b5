# plant=default plus three effects outside the parametric model class of train.model=ls
# (docs/identification.md gives each effect's form, source and magnitude). Same keys as default.yaml
# plus the effect keys; plant=default itself is unchanged.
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
# Sigmoid (Stribeck-like) friction, the form Gaz et al. 2019 identified on the Franka Panda:
# tau_f = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3)), zero at rest.
# The Panda's seven joints: phi1 0.30-1.28 N*m, phi2 5-17 s/rad, |phi3| <= 0.05 rad/s.
# A robot that publishes its identified values (robot.friction_phi1..3, e.g. robot=panda) uses
# them; the others get these generic ones.
sigmoid_phi1: ${oc.select:robot.friction_phi1,0.3}   # N*m (0.3 N*m extra at full speed; MuJoCo's Coulomb stays)
sigmoid_phi2: ${oc.select:robot.friction_phi2,8.0}   # s/rad
sigmoid_phi3: ${oc.select:robot.friction_phi3,0.03}  # rad/s: asymmetric, like the Panda's
# Position-dependent torque ripple of the drives (form: Holtz & Springob 1996, a sum of harmonics
# periodic in the drive angle): tau_r = sum_k A_k sin(k q), cycles per joint revolution.
ripple_harmonics: [1, 2, 3]
ripple_amplitude: [0.1, 0.05, 0.03]   # N*m per harmonic (every joint)
# Load-dependent friction (form: Hamon, Gautier and Garrec 2011): extra Coulomb friction
# mu |tau_motor| tanh(qd / v), growing with the transmitted torque.
load_friction: 0.02      # 2 % of the motor torque (0.6 N*m at joint 2's 30 N*m peak)
load_friction_velocity: 0.05  # rad/s
