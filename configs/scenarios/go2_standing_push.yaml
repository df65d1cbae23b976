# Go2 standing with pushes (robustness): the simulator pushes the base sideways and forwards while
# the controller holds the standing pose; the feet must stay on the ground and the base return.
#   ciid scenario go2_standing_push [--set push=60] [--set mu=0.5]
name: go2_standing_push
description: Go2 holding its standing pose against lateral and forward pushes on the base
plot: generic
duration: 2.0
parameters:
  push: 40.0           # N, push force (0.1 s each)
  mu: 0.8

environment:
  objects:
    - {name: ground, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: $mu}

controller:
  file: ../controllers/go2_standing.yaml
  # The default qpcc penalty schedule, as in go2_jumping (measured to hold the feet in the loop).
  set:
    solver: {max_iter: 2000, eps_abs: 1.0e-10, eps_rel: 1.0e-10}

# For --processes: the ciidd lockstep config (its controller file is replaced by this scenario's).
daemon:
  file: ../daemon/go2_qpcc_lockstep.yaml

scene:
  robot:
    urdf: ../robots/go2/go2.urdf
    floating_base: true
  contact:
    links: [FL_foot, FR_foot, RL_foot, RR_foot, base]
    margin: 0.01
    max_contacts: 16
  pushes:
    - {frame: base, force: [0.0, $push, 0.0], start: 0.3, duration: 0.1}
    - {frame: base, force: [$push, 0.0, 0.0], start: 1.0, duration: 0.1}
  sim:
    dt: 0.001
    solver: admm

initial:
  joints: {FL_hip_joint: 0.0, FL_thigh_joint: 0.8, FL_calf_joint: -1.5,
           FR_hip_joint: 0.0, FR_thigh_joint: 0.8, FR_calf_joint: -1.5,
           RL_hip_joint: 0.0, RL_thigh_joint: 0.8, RL_calf_joint: -1.5,
           RR_hip_joint: 0.0, RR_thigh_joint: 0.8, RR_calf_joint: -1.5}
  on_ground: true

track_frame: base

script:
  - name: stand
    duration: 2.0

metrics:
  base_deviation_max: {kind: path_error_max, task: base, max: 0.03, unit: m}
  orientation_max:    {kind: max_of, column: ori_err_base, max: 0.1, unit: rad}
  base_return:        {kind: path_error_max, task: base, phases: [stand], skip: 1.8, max: 0.01, unit: m}
  feet_on_ground:     {kind: contact_fraction, min: 1.0}
  contacts_remade:    {window: 0.2, min: 4}
  failures:           {max: 0}
  # Ticks whose solve stopped at max_iter (5 ms each at the Go2's size): 48 of 2000 before the
  # polish's analytic-Hessian fallback (the feet sliding under the push), 0 with it.
  not_converged:      {kind: not_converged_fraction, max: 0.005}
