# Go2 jumping: a base-height target above what the legs reach while the feet stay down.
# The controller decides by itself to break contact (paper Fig. 1, bottom).
robot:
  urdf: ../robots/go2/go2.urdf
  floating_base: true
environment: ../environments/flat_ground.yaml
dt: 0.001
contact:
  links: [FL_foot, FR_foot, RL_foot, RR_foot]
  margin: 0.01        # feet within 1 cm of the ground are contact candidates
  max_contacts: 4     # one sphere per foot
regularization:
  torques: 1.0e-8       # weight on torque impulses (toward zero)
  # Weight on contact impulses toward the load shared by all feet (the minimum-norm impulses that
  # hold the robot still this tick): with the polish (exact optimum) a lightly loaded foot otherwise
  # slides or lifts to help the low-weight posture task, since neither costs anything
  # (docs/controller.md, "Cost"). At rest the reference is the equilibrium itself: no bias.
  contacts: 1.0e-3
  contacts_toward: equilibrium
joint_limits:
  enabled: true
  weight: 1.0e4
  # Slow a joint down before its limit (rad/s²). Without it, the hips swung out at up to 16 rad/s in
  # the push phase after lift-off and met their 1.047 rad limit at 8.6 rad/s. The one-tick window
  # then asked them to stop in a tick: every joint at its torque limit, and a pitch kick that
  # landed the high jumps 0.17-0.21 rad pitched. Over 20 jump variations (exact / lag / quantized
  # + lag), runs within every bound: 15 / 16 / 15 without it, 19 / 19 / 19 at 150. 100, 120, 200
  # and 300 gave 19/17, 19/18, 18/15 and 18/16 (exact / quantized + lag), 30 and 50 worse
  # (docs/controller.md, "Joint limits").
  braking: 150
solver:
  # Small initial penalties with a strong mode profile: measured to converge on these problems
  # (Go2 standing: 116 iterations; the qpcc defaults stop at max_iter). The closed-loop jump
  # scenario (configs/scenarios/go2_jumping.yaml) overrides this with the default schedule.
  penalty_init: 1.0e-5
  mode_penalty_ratio: 1.0e6
  max_iter: 3000
  eps_abs: 1.0e-9
  eps_rel: 1.0e-9
tasks:
  # The base pose as two tasks on the root frame (position, orientation), so a jump script can let
  # go of the height in flight (nothing can change it there) while the orientation stays held.
  - name: base
    type: base_pose
    mask: [1, 1, 1, 0, 0, 0]
    weight: [10, 10, 100, 0, 0, 0]
    kp: [50, 50, 400, 0, 0, 0]
    kd: [14, 14, 40, 0, 0, 0]
    target:
      position: [0.0, 0.0, 0.55]
  - name: base_orientation
    type: base_pose
    mask: [0, 0, 0, 1, 1, 1]
    weight: [0, 0, 0, 100, 100, 100]
    kp: [0, 0, 0, 100, 100, 100]
    kd: [0, 0, 0, 20, 20, 20]
    target:
      rpy: [0.0, 0.0, 0.0]
  - name: posture
    type: posture
    weight: 0.01
    kp: 50
    kd: 14
    target:
      q: {FL_hip_joint: 0.0, FL_thigh_joint: 0.8, FL_calf_joint: -1.5,
          FR_hip_joint: 0.0, FR_thigh_joint: 0.8, FR_calf_joint: -1.5,
          RL_hip_joint: 0.0, RL_thigh_joint: 0.8, RL_calf_joint: -1.5,
          RR_hip_joint: 0.0, RR_thigh_joint: 0.8, RR_calf_joint: -1.5}
  # The feet's contact velocity (docs/controller.md, "Contact velocity"): zero while they stick, so
  # it costs nothing there; a foot that slides, or hovers within the margin (brought down at
  # kp * gap), costs. Off here (weight 0): the jump scenario turns it on after touchdown.
  - name: stance
    type: contact_velocity
    links: [FL_foot, FR_foot, RL_foot, RR_foot]
    weight: [0, 0, 0]
    kp: 10
  # The centroidal angular momentum (about the CoM), asked back to zero at kd. Off here (weight
  # scale 0): the jump scenario turns it on for the push only. The four legs extending together
  # give the body a pitch momentum the base tasks do not see (measured -0.27 N m s at lift-off,
  # kept in flight: the base pitched at -0.6 rad/s), and nothing can change it once the feet are off
  # the ground (docs/scenarios.md, "Landing pitch").
  - name: momentum
    type: angular_momentum
    weight: 1
    kd: 20
    target:
      weight_scale: 0
