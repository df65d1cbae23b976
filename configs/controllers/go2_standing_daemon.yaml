# Go2 standing for ciidd (configs/daemon/go2_qpcc.yaml): go2_standing.yaml with the QPCC solver's
# default penalty schedule. The tuned schedule of go2_standing.yaml (penalty_init 1e-5,
# mode_penalty_ratio 1e6) converges on the controller tests' static states but lost a foot contact
# in the 2 s closed loop with ciid-sim (tests/daemon/qpcc_closed_loop_test.cpp); these settings hold
# it. One schedule for both waits on the QPCC convergence work (issue 3).
# Go2 standing on flat ground: hold the base pose, keep a nominal posture (low weight).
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
solver:
  eps_abs: 1.0e-10
  eps_rel: 1.0e-10
  max_iter: 2000
  polish: true
tasks:
  - name: base
    type: base_pose
    weight: [10, 10, 100, 100, 100, 100]
    kp: [50, 50, 100, 100, 100, 100]
    kd: [14, 14, 20, 20, 20, 20]
    target:
      position: [0.0, 0.0, 0.30]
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
