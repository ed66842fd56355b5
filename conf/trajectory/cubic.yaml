# Cubic-spline baseline (paper Sec. IV-A.4): 100 waypoints covering the range of motion.
name: cubic
family: cubic
uses_stage1: false
t_fin: 180.0          # s
dt: 0.001             # s
tag: 102              # seed space: SeedSequence([seed, tag])
# including the rest points q = 0 at both ends: 100 per 180 s (config/axes.py's per_180s), the
# waypoint rate of the paper's 180 s at any t_fin, at least 4 (10 s: 6)
n_waypoints: ${per_180s:100,${.t_fin},4}
amplitude_fraction: 0.95  # waypoints drawn in amplitude_fraction * [q_min, q_max]
amplitude: null       # optional extra bound |q| <= amplitude (rad)
spacing_power: 0.5    # segment duration ~ (step size)^power; 0 = uniform knots
min_scale: 0.5        # refuse (exit 2) if the rate limits need the waypoints shrunk below this
