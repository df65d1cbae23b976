# Go2 jumping (paper Sec. IV, Fig. 5): from standing, the base-height target dips, then rises fast
# enough that the controller itself breaks the four foot contacts (it is never told to), the robot
# flies, lands, and the contacts are re-established and held.
#   ciid scenario go2_jumping [--set jump_height=0.08] [--set mu=0.5]
name: go2_jumping
description: Go2 jump driven by a base-height target alone; contact breaking and landing left to the QPCC
plot: jumping
duration: 2.0
parameters:
  jump_height: 0.10    # m, base-height target above standing at the top of the push
  crouch: 0.05         # m, dip before the push
  push_time: 0.20      # s, crouch to top of the target
  flight_weight: 0.001  # base-height weight scale in flight
  flight_orientation_weight: 0.1
  flight_posture_weight: 100.0
  land_sink: 0.03      # m, the height target at touchdown is this far below standing
  # At touchdown the height target drops this far below the landing height and comes back over
  # recover_time: a hard landing squats (base down to 8-20 cm), and a target still at the standing
  # height turned the rise from there into a second hop (the critically damped PD peaks at ~1.7 m/s
  # from 25 cm below), the feet leaving the ground (20 variations: 13 of 20 within bounds in
  # lockstep and on the CAN path; 16 and 16 with it, docs/scenarios.md).
  absorb: 0.15         # m
  recover_time: 0.3    # s
  land_posture_weight: 30.0  # posture weight scale after touchdown (brings every foot down)
  # After touchdown the `stance` task (contact_velocity): a foot within the contact margin but above
  # the ground is asked down at kp * gap (weight on the normal axis: 1-5 measured to re-make all
  # four on the CAN path, 10 and 30 not); the tangential (no-slip) weight is 0: with 1-300 the
  # landed robot tipped over (docs/scenarios.md).
  stance_slip_weight: 0.0
  stance_down_weight: 3.0
  mu: 0.8              # ground friction (the controller's model and the simulator's)
  # Weight scale of the controller's `momentum` task (angular momentum to zero) in the push; off
  # elsewhere (in flight nothing can change it; on for the whole run at 100, the landings on the
  # quantized path re-made fewer feet: 16 of 20).
  # With it the pitch momentum at lift-off falls from -0.25 to -0.18 N m s (nominal) and the
  # landing orientation error from 0.10 to 0.06 rad on average over 20 variations (max 0.18 ->
  # 0.10). Runs within every bound over those 20 on the four paths: 75 of 80 without, 80 with 50-60,
  # 79 with 40 or 70, 77 with 100, 73 with 200 (docs/scenarios.md, "Landing pitch").
  push_momentum_weight: 60.0

environment:
  objects:
    - {name: ground, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: $mu}

controller:
  file: ../controllers/go2_jumping.yaml
  # The qpcc default penalty schedule (penalty_init 0.1, mode_penalty_ratio 1e3), as ciidd's
  # go2_standing_daemon.yaml. Measured in this loop: it keeps the four feet sticking through the
  # crouch and the push and breaks all four together at lift-off, although it often stops at
  # max_iter while in contact. The config's own schedule (1e-5 / 1e6) converges on static states
  # but here predicted sliding feet and lost one as soon as the base target moved.
  set:
    solver: {max_iter: 2000, eps_abs: 1.0e-10, eps_rel: 1.0e-10}
    tasks.stance.weight: [$stance_slip_weight, $stance_slip_weight, $stance_down_weight]
  # Over CAN (`--can`) the joint state is the MIT replies': 16-bit position over ±12.5 rad, i.e.
  # 2.5e-4 rad at the hip and thigh (gear 1.5; 1.5e-4 at the calf), one tick old. Taken as is, the
  # quantized position puts the feet's gaps off by tens of µm, which the one-tick contact model
  # turns into large normal velocities: the landing ended on 0-3 feet (tests/integration/
  # can_path_test.cpp). The estimate keeps the controller's own prediction within one step of
  # each reading and takes the loaded feet's normal velocity as zero (docs/controller.md).
  can_set:
    measured_state: {joint_position_gain: 0.0, joint_position_step: 2.543e-4, project_contacts: true}

scene:
  robot:
    urdf: ../robots/go2/go2.urdf
    floating_base: true
  contact:
    links: [FL_foot, FR_foot, RL_foot, RR_foot, base]
    margin: 0.01
    max_contacts: 16
  sim:
    dt: 0.001
    solver: admm

initial:               # standing posture, feet resting on the ground
  joints: {FL_hip_joint: 0.0, FL_thigh_joint: 0.8, FL_calf_joint: -1.5,
           FR_hip_joint: 0.0, FR_thigh_joint: 0.8, FR_calf_joint: -1.5,
           RL_hip_joint: 0.0, RL_thigh_joint: 0.8, RL_calf_joint: -1.5,
           RR_hip_joint: 0.0, RR_thigh_joint: 0.8, RR_calf_joint: -1.5}
  on_ground: true

track_frame: base
# For --processes: the ciidd lockstep config (its controller file is replaced by this scenario's).
daemon:
  file: ../daemon/go2_qpcc_lockstep.yaml

script:
  - name: stand
    duration: 0.2
    tasks:
      stance: {weight: 0.0, ramp: 0.0}   # on from touchdown only: the push must lift the feet
  - name: crouch
    duration: 0.25
    tasks:
      base: {move: [0.0, 0.0, "${-crouch}"]}
  - name: push         # the target rises fast: the legs run out of stroke, the feet must leave
    duration: $push_time
    tasks:
      base: {move: [0.0, 0.0, "${crouch + jump_height}"]}
      momentum: {weight: $push_momentum_weight, ramp: 0.0}
  - name: flight       # ballistic: the height cannot be tracked, so the base task lets go, the
    duration: 0.05     # legs take the landing posture; ends at touchdown (predicted force)
    until: contact
    threshold: 20.0
    timeout: 1.0
    tasks:
      base: {weight: $flight_weight, move: [0.0, 0.0, "${-jump_height - land_sink}"], ramp: 0.0}
      base_orientation: {weight: $flight_orientation_weight, ramp: 0.0}
      posture: {weight: $flight_posture_weight, ramp: 0.0}
      momentum: {weight: 0.0, ramp: 0.0}
  - name: land         # the base task takes over again and brakes the fall
    duration: 0.3
    tasks:
      base: {weight: 1.0, move: [0.0, 0.0, "${land_sink - absorb}"], ramp: 0.0}
      base_orientation: {weight: 1.0, ramp: 0.1}
      posture: {weight: $land_posture_weight, ramp: 0.1}
      stance: {weight: 1.0, ramp: 0.0}
  - name: recover      # the height target back to standing (smooth ramp)
    duration: $recover_time
    tasks:
      base: {move: [0.0, 0.0, $absorb]}
  - name: hold
    duration: 1.0
    expect: stick

metrics:
  apex_error:        {kind: apex_error, target: "${jump_height}", max: 0.03, unit: m}
  flight_time:       {min: 0.05, unit: s}
  contacts_broken_by_controller: {min: 4}
  contacts_remade:   {window: 0.2, min: 4}   # feet resting on the ground in the simulator
  # Not bounded yet: feet carrying >= 1 N, and feet the controller predicts sticking, over the end.
  # While the QPCC stops at max_iter on the standing robot (before the solver rewrite), the load of
  # the statically indeterminate stance often ends on three feet, the fourth resting unloaded and
  # labelled break or slide.
  loaded_at_end:     {window: 0.2}
  sticking_at_end:   {window: 0.2}
  landing_orientation_error: {task: base_orientation, window: 0.5, max: 0.15, unit: rad}
  joint_limit_violation: {kind: max_of, column: limit_violation, max: 0.02, unit: rad}
  failures:          {max: 0}
  max_penetration:   {max: 0.005, unit: m}
