# The Franka Emika Panda, 7 DoF: franka_ros's URDF with the inertials identified by Gaz et al.
# (RA-L 2019). Numbers and their sources: robots/panda/README.md. Paths are relative to the folder
# that holds conf/ (the repository root, or the installed package).
name: panda
urdf: robots/panda/robot.urdf
mjcf: robots/panda/robot.xml
q_min: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]   # rad (Franka datasheet)
q_max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
qd_max: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]                  # rad/s
qdd_max: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]                      # rad/s^2 (libfranka)
# Evaluation feedback gains: with Kd = 30 everywhere, dt * max eig(M^-1 Kd) reaches 2.2 over the
# range (the 1 kHz loop diverges above 2; the paper's arm at Kd = 30: 1.6). These keep it at 0.95,
# with kp / kd = 7.5 as on the paper's arm (robots/panda/README.md).
eval_kp: [150.0, 150.0, 75.0, 75.0, 22.5, 22.5, 11.25]   # N·m/rad
eval_kd: [20.0, 20.0, 10.0, 10.0, 3.0, 3.0, 1.5]         # N·m·s/rad
locked_joints: null
# Friction identified by Gaz et al. (RA-L 2019): tau_f = phi1 / (1 + exp(-phi2 (qd + phi3)))
# - phi1 / (1 + exp(-phi2 phi3)); plant=realistic uses these values.
friction_phi1: [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]           # N*m
friction_phi2: [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]                 # s/rad
friction_phi3: [0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526] # rad/s
