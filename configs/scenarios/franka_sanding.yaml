# Franka sanding (paper Sec. IV, Fig. 4): the pad comes down onto the table, makes contact, tracks a
# normal force while sliding along an L-shaped path on the table top, then comes to rest pressing.
#   ciid scenario franka_sanding [--set force=30] [--set mu=0.6] [--set table_height=0.25]
name: franka_sanding
description: Panda sanding pad pressed on a table with a normal-force target while sliding (6D task)
plot: sanding
duration: 8.0
parameters:
  force: 20.0          # N, normal force target in contact
  mu: 0.4              # table friction (the controller's model and the simulator's)
  table_height: 0.30   # m, height of the table top
  speed: 0.05          # m/s, pad speed along the path
  touch: 2.0           # N, predicted normal force that counts as "in contact" for the script

# The world, shared by the controller config and the simulator scene.
environment:
  objects:
    - {name: floor, type: plane, point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0], mu: 0.6}
    - name: table
      type: box
      position: [0.55, 0.0, "${table_height / 2}"]
      size: [0.6, 1.0, $table_height]
      mu: $mu

controller:
  file: ../controllers/panda_sanding.yaml
  set: {}             # dotted keys of the controller config to override
  # Over CAN (`--can`) the joint state is the MIT replies' (configs/hw/panda_vcan_buses.yaml),
  # one tick old: 16-bit position over ±12.5 rad (3.815e-4 rad a step on every joint, 0.1-0.2 mm
  # at the pad), 12-bit velocity over ±8 rad/s (AK80-64, 3.907e-3 rad/s) and ±65 rad/s (Mini
  # Cheetah, 3.175e-2 rad/s; at rest the wrist reads -0.0159, half a step). Taken as is, the
  # one-tick contact row turns the position step into hundreds of newtons (in contact 0.4% of the
  # ticks). Here: the pad's gaps estimated within the readings' quantization band
  # (gap_observer), closed at 0.3 a tick (gap_stabilization), loaded spheres without normal
  # velocity, and the joint velocities estimated from the controller's own prediction: the
  # reading is one tick old (delay_ticks 1), the estimate moves 0.3 of the way to it each tick
  # and stays within one step of it. With gain 0 (the prediction alone, held in the cell) the
  # estimate drifted to the cell's edge and stayed there: a phantom 3 mm/s at the pad, which
  # hovered 0.5 mm above the table through the touch phase (docs/controller.md, "Measured state"
  # and "Contact gaps", with the figures measured).
  can_set:
    contact.gap_stabilization: 0.3
    contact.gap_observer: true
    measured_state:
      delay_ticks: 1
      joint_position_step: [3.815e-4, 3.815e-4, 3.815e-4, 3.815e-4, 3.815e-4, 3.815e-4, 3.815e-4]
      joint_velocity_gain: 0.3
      joint_velocity_step: [3.907e-3, 3.907e-3, 3.907e-3, 3.907e-3, 3.175e-2, 3.175e-2, 3.175e-2]
      project_contacts: true

scene:                 # ciid-sim scene (docs/scenes.md); environment and initial state filled in
  robot:
    urdf: ../robots/panda/panda.urdf
    floating_base: false
  contact:
    links: [sanding_pad]
    margin: 0.005
    max_contacts: 8
  sim:
    dt: 0.001
    solver: admm

initial:               # pad 2 cm above the table, pointing down (IK from the ready pose)
  joints: {panda_joint1: 0.0, panda_joint2: -0.3, panda_joint3: 0.0, panda_joint4: -2.2,
           panda_joint5: 0.0, panda_joint6: 2.0, panda_joint7: 0.785}
  ik: {frame: sanding_pad, position: [0.45, -0.05, "${table_height + 0.02}"], rpy: ["${pi}", 0.0, 0.0]}

track_frame: sanding_pad
# For --processes: the ciidd lockstep config (its controller file is replaced by this scenario's).
daemon:
  file: daemon/panda_lockstep.yaml

# Target script: phases in order; each task change ramps from the phase-start value over `ramp`
# seconds (default the phase duration). A velocity target moves the position target along.
script:
  - name: settle
    duration: 0.1
    tasks:
      pad_force: {weight: 0.0, force: $touch, ramp: 0.0}
  - name: approach     # down at 4 cm/s for 1.3 cm
    duration: 0.375
    tasks:
      pad_z: {velocity: [0.0, 0.0, -0.04], ramp: 0.05}
  - name: touch        # then at 1 cm/s until the controller predicts a contact force
    duration: 0.05
    until: contact
    threshold: $touch
    timeout: 2.0
    tasks:
      pad_z: {velocity: [0.0, 0.0, -0.01], ramp: 0.05}
  # One tick: the force task takes over; the height task stays on at a tenth of its weight, its
  # target on the table top. While the pad is loaded it costs nothing measurable (force and
  # height agree); when the controller breaks the contact it holds the pad at the table. Without
  # it nothing but the posture task acted on the height, and a broken contact let the pad rise
  # 13 cm (CAN link, quantized and one tick old: force max up to 0.8 kN, in contact 0.61).
  - name: engage
    duration: 0.001
    tasks:
      pad_z: {weight: 0.1, velocity: [0.0, 0.0, 0.0], ramp: 0.0}
      pad_force: {weight: 1.0, ramp: 0.0}
  - name: press        # the force target ramps up
    duration: 0.5
    tasks:
      pad_z: {position: [0.0, 0.0, $table_height], ramp: 0.0}
      pad_force: {force: $force, ramp: 0.4}
  - name: accelerate
    duration: 0.3
    tasks:
      pad_xy: {velocity: [$speed, 0.0, 0.0]}
  - name: slide_x
    duration: 1.6
    expect: slide
  - name: turn
    duration: 0.6
    expect: slide
    tasks:
      pad_xy: {velocity: [0.0, $speed, 0.0]}
  - name: slide_y
    duration: 1.2
    expect: slide
  - name: stop
    duration: 0.3
    tasks:
      pad_xy: {velocity: [0.0, 0.0, 0.0]}
  - name: rest         # the shear let go: the force moves to the cone's centre (paper Fig. 1)
    duration: 1.0
    expect: stick
    tasks:
      pad_shear: {weight: 1.0, force: $force, ramp: 0.1}

metrics:
  force_rms:            {kind: force_error_rms, task: pad_force, phases: [accelerate, slide_x, turn, slide_y, stop, rest], max: 1.0, unit: N}
  force_max:            {kind: force_error_max, task: pad_force, phases: [accelerate, slide_x, turn, slide_y, stop, rest], max: 3.0, unit: N}
  force_prediction_rms: {kind: force_prediction_rms, phases: [press, accelerate, slide_x, turn, slide_y, stop, rest], max: 1.0, unit: N}
  slide_fraction:       {kind: mode_fraction, mode: slide, phases: [slide_x, turn, slide_y], min: 0.9}
  stick_fraction:       {kind: mode_fraction, mode: stick, phases: [rest], skip: 0.2, min: 0.9}
  in_contact_fraction:  {kind: contact_fraction, phases: [press, accelerate, slide_x, turn, slide_y, stop, rest], skip: 0.05, min: 0.99}
  path_rms:             {kind: path_error_rms, task: pad_xy, phases: [accelerate, slide_x, turn, slide_y, stop, rest], max: 0.002, unit: m}
  path_max:             {kind: path_error_max, task: pad_xy, phases: [accelerate, slide_x, turn, slide_y, stop, rest], max: 0.005, unit: m}
  pad_tilt_max:         {kind: max_of, column: ori_err_pad_orientation, phases: [press, accelerate, slide_x, turn, slide_y, stop, rest], max: 0.05, unit: rad}
  joint_limit_violation: {kind: max_of, column: limit_violation, max: 0.01, unit: rad}
  # Reported, not bounded: the touch phase's length. Today it always ends on its 2 s timeout, in
  # every mode (measured, session 8: predicted force 0.0 on every touch tick, exact data too): a
  # height task alone never asks the table for force, the pad rests on it unloaded while the
  # height target sinks 2 cm below. With the force task on in the touch phase (pad_force weight 1)
  # it ends by contact at 0.57-0.59 s and the nominal run meets every bound, but the rest phase
  # then starts 1.4 s earlier and table_height=0.25 misses stick_fraction (0.55 with a 1 s rest,
  # 0.78 with polish_try_stick: micro-slides predicted at rest): not shipped yet.
  touch_duration:       {kind: phase_duration, phase: touch, unit: s}
  failures:             {max: 0}
  max_penetration:      {max: 0.002, unit: m}
  # Reported, not bounded: the largest simulator force while the pad comes down and the force task
  # takes over (rigid contact: the touch-down at 1 cm/s is one impulsive step, 34 N measured; at
  # 4 cm/s it was 117 N, and 230 N on the engage tick where the QPCC stopped at max_iter).
  touchdown_force_peak: {kind: max_of, column: sim_fn, phases: [approach, touch, engage, press], unit: N}
  # The shear the pad holds at rest (simulator), after the pad_shear task's 0.1 s ramp. Without
  # that task it stayed μ × the force (8 N at 20 N, exact data too) on the friction cone's edge,
  # where the CAN readings' noise tips the stick into a slide (docs/scenarios.md, "The stuck pad").
  # Measured with it, 60 variations: 0.000 N on exact data, at most 0.082 N on the CAN link.
  rest_shear_max:       {kind: max_of, column: sim_ft, phases: [rest], skip: 0.2, max: 0.5, unit: N}
