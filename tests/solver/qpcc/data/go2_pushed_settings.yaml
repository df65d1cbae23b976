# The go2_standing_push scenario's solver settings (configs/scenarios/go2_standing_push.yaml).
max_iter: 2000
eps_abs: 1.0e-10
eps_rel: 1.0e-10
