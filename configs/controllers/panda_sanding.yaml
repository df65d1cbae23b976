# Panda sanding (paper Fig. 1 top, Fig. 4): 6D tracking of the sanding pad. The pad's x/y follow a
# path on the table, its orientation is held pad-down, its height is tracked while approaching
# (pad_z) and handed over to the normal-force task (pad_force) once in contact. The scenario
# (configs/scenarios/franka_sanding.yaml) switches the two with the tasks' weight_scale.
robot:
  urdf: ../robots/panda/panda.urdf
  floating_base: false
environment: ../environments/sanding_table.yaml
dt: 0.001
contact:
  links: [sanding_pad]
  margin: 0.005
  max_contacts: 5      # the pad's five spheres
regularization:
  torques: 1.0e-10        # weight on torque impulses (toward zero)
  # Weight on contact impulses: above the torque weight, so with the pad at rest the controller
  # does not lean on friction to save torque (tangential impulses stay inside the cone: stick).
  contacts: 1.0e-6
solver:
  # Small initial penalties with a strong mode profile: measured to converge on these problems
  # (Go2 standing: 116 iterations; the qpcc defaults stop at max_iter).
  penalty_init: 1.0e-5
  mode_penalty_ratio: 1.0e6
  max_iter: 3000
  eps_abs: 1.0e-9
  eps_rel: 1.0e-9
  # The polish (exact optimum of the identified mode piece, the qpcc default): with it the pad's
  # orientation weight below must be high enough that the pad does not creep at rest
  # (docs/controller.md, "Status").
  polish: true
  # A warm start keeps a sticking pad sticking while its force stays inside the cone, which with
  # cheap torques it does while the path pulls the pad away: on a one-tick-old state the pad never
  # slid (path 13 cm off). The check polishes the sliding piece too when the no-slip rows pull.
  # The threshold is relative to a gradient scale that the 1e6 force weight sets: at 30 N, 1e-6
  # kept the pad stuck 0.25 s into the accelerate phase (pull 0.35 against 0.42; path max 5.7 mm).
  # 1e-7 then slid at rest on CAN data (quantized + lag: 5 of 30 variations within bounds, 24 at
  # 3e-7; docs/controller.md, "Rest hold").
  polish_try_slide: true
  polish_slide_threshold: 3.0e-7
tasks:
  - name: pad_xy
    type: frame_position
    frame: sanding_pad
    mask: [1, 1, 0]
    weight: 100
    kp: 400
    kd: 40
    # At rest the PD would continue every velocity-reading step and correct every micrometre, and
    # the pad can only give that by sliding: it slid in half the rest ticks on CAN data. Held
    # within 1 mm and 5 mm/s (released past 2 mm), together with the orientation hold below.
    hold: {error: 1.0e-3, velocity: 5.0e-3}
    target:
      velocity: [0.05, 0.0, 0.0]
  - name: pad_orientation
    type: frame_orientation
    frame: sanding_pad
    # With the polish the optimum loads one of the pad's five spheres, and at rest the pad crept by
    # turning about it (slide, never stick). 1e4 makes that turn cost more than sticking: measured
    # in franka_sanding, 1e3 never slides (path error 0.13 m), 3e3 to 1e6 meet every bound.
    weight: 1.0e4
    kp: 100
    kd: 20
    # Holds only with pad_xy (the holds on one frame act together), so not through the slides.
    hold: {error: 0.02, velocity: 0.05}
    target:
      rpy: [3.141592653589793, 0.0, 0.0]
  - name: pad_force
    type: contact_force
    links: [sanding_pad]
    mode: normal
    weight: 1.0e6
    target:
      force: 20.0
  - name: pad_z
    type: frame_position
    frame: sanding_pad
    mask: [0, 0, 1]
    weight: 100
    kp: 100
    kd: 20
  - name: posture
    type: posture
    weight: 1.0e-4
    kp: 10
    kd: 6
  # Last in the list: the rows' order is the arithmetic's, and the quantized-only sanding path is
  # chaotic in it (second in the list: 51 of 60 variations within bounds there, 58 last).
  # The pad's whole contact force in world axes, toward (0, 0, f): no shear. Off (weight_scale 0)
  # until a script switches it on at rest (configs/scenarios/franka_sanding.yaml). Without it the
  # pad held the friction of the stop, μ f sideways (8 N at 20 N), on the cone's edge all through
  # the rest: the arm's torques can balance any tangential force, and only the contact
  # regularization pulled it inward, below the solver's resolution (docs/scenarios.md, "The stuck
  # pad, the velocity hold and the friction at the cone's edge").
  - name: pad_shear
    type: contact_force
    links: [sanding_pad]
    mode: full
    weight: 1.0e4
    target:
      force: [0.0, 0.0, 20.0]
      weight_scale: 0.0
