# A 4-DoF test arm: the paper's arm plus a wrist pitch joint (robots/yaw_pitch_pitch_pitch/README.md).
# Paths are relative to the folder that holds conf/
# (the repository root, or the installed package).
name: yaw_pitch_pitch_pitch
urdf: robots/yaw_pitch_pitch_pitch/robot.urdf
mjcf: robots/yaw_pitch_pitch_pitch/robot.xml
q_min: [-1.5, -1.5, -1.5, -1.5]              # rad
q_max: [1.5, 1.5, 1.5, 1.5]
qd_max: [5.0, 5.0, 5.0, 5.0]                 # rad/s
qdd_max: [30.0, 30.0, 30.0, 30.0]            # rad/s^2
eval_kp: [225.0, 225.0, 225.0, 60.0]   # N·m/rad: the light wrist needs lower gains at 1 kHz
eval_kd: [30.0, 30.0, 30.0, 8.0]       # N·m·s/rad (robots/README.md, step 5)
locked_joints: null
