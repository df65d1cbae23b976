# Panda free-space tracking (no contact): the sanding pad follows a square in a vertical plane with
# its orientation held, 6D (frame_pose) task. Checks the tracking error and that the controller
# never predicts a contact in free space.
#   ciid scenario panda_free_space [--set side=0.15] [--set period=1.0]
name: panda_free_space
description: Panda pad pose tracking along a square, no contact
plot: generic
duration: 3.0
parameters:
  side: 0.10           # m, side of the square
  period: 0.6          # s, per side

controller:
  file: ../controllers/panda_free_space.yaml
  set: {}

scene:
  robot:
    urdf: ../robots/panda/panda.urdf
    floating_base: false
  sim:
    dt: 0.001
    solver: admm

initial:
  joints: {panda_joint1: 0.0, panda_joint2: -0.3, panda_joint3: 0.0, panda_joint4: -2.2,
           panda_joint5: 0.0, panda_joint6: 2.0, panda_joint7: 0.785}
  ik: {frame: sanding_pad, position: [0.45, 0.0, 0.45], rpy: ["${pi}", 0.0, 0.0]}

track_frame: sanding_pad
# For --processes: the ciidd lockstep config (its controller file is replaced by this scenario's).
daemon:
  file: daemon/panda_lockstep.yaml

script:
  - name: hold
    duration: 0.2
  - {name: side1, duration: $period, tasks: {pad_pose: {move: [$side, 0.0, 0.0]}}}
  - {name: side2, duration: $period, tasks: {pad_pose: {move: [0.0, 0.0, "${-side}"]}}}
  - {name: side3, duration: $period, tasks: {pad_pose: {move: ["${-side}", 0.0, 0.0]}}}
  - {name: side4, duration: $period, tasks: {pad_pose: {move: [0.0, 0.0, $side]}}}
  - name: rest
    duration: 0.4

metrics:
  path_max:        {kind: path_error_max, task: pad_pose, axes: xyz, max: 0.002, unit: m}
  orientation_max: {kind: max_of, column: ori_err_pad_pose, max: 0.01, unit: rad}
  contacts:        {kind: max_of, column: ctrl_contacts, max: 0}
  joint_limit_violation: {kind: max_of, column: limit_violation, max: 0.0, unit: rad}
  failures:        {max: 0}
