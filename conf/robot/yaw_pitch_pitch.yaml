# The paper's 3-DoF yaw-pitch-pitch arm (Sec. IV-A). Numbers and their origin:
# robots/yaw_pitch_pitch/README.md. Paths are relative to the folder that holds conf/
# (the repository root, or the installed package).
name: yaw_pitch_pitch
urdf: robots/yaw_pitch_pitch/robot.urdf     # CAD model (nominal): Stage 1 M(q), controller model
mjcf: robots/yaw_pitch_pitch/robot.xml      # plant, with the effects of conf/plant on top
q_min: [-1.5, -1.5, -1.5]                   # rad, range of motion (paper Sec. IV-B.1)
q_max: [1.5, 1.5, 1.5]
qd_max: [5.0, 5.0, 5.0]                     # rad/s, |qd| <= qd_max (qd_min = -qd_max)
qdd_max: [30.0, 30.0, 30.0]                 # rad/s^2, |qdd| <= qdd_max
eval_kp: 225.0                              # N·m/rad, the evaluation's feedback gains (evaluate.kp)
eval_kd: 30.0                               # N·m·s/rad (evaluate.kd); see robots/README.md, step 5
locked_joints: null                         # joint (1-based) -> held angle, rad; null: all free
