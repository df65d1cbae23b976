# The Go2 of configs/scenes/go2_drop.yaml facing ciidd over vcan (configs/daemon/
# go2_qpcc_lockstep_vcan.yaml): emulated MIT drivers on vcan0..vcan3, base state over DDS, zero
# scene torque. The integration test sets robot.initial.position to the standing height.
duration: 2.0
robot:
  urdf: ../../configs/robots/go2/go2.urdf
  floating_base: true
  initial:
    position: [0.0, 0.0, 0.40]
    joints:
      FL_hip_joint: 0.0
      FR_hip_joint: 0.0
      RL_hip_joint: 0.0
      RR_hip_joint: 0.0
      FL_thigh_joint: 0.8
      FR_thigh_joint: 0.8
      RL_thigh_joint: 0.8
      RR_thigh_joint: 0.8
      FL_calf_joint: -1.5
      FR_calf_joint: -1.5
      RL_calf_joint: -1.5
      RR_calf_joint: -1.5
  joints:
    armature: 0.01     # reflected rotor inertia, kg m² (estimate; the URDF has none)
    damping: 0.05
environment:
  objects:
    - name: ground
      type: plane
      point: [0.0, 0.0, 0.0]
      normal: [0.0, 0.0, 1.0]
      mu: 0.8
contact:
  links: [FL_foot, FR_foot, RL_foot, RR_foot, base]
  margin: 0.01
  max_contacts: 16
control:
  mode: zero          # the daemon drives the robot
interfaces:
  can:
    config: ../../configs/hw/go2_vcan_buses.yaml   # MIT-mode drivers on vcan0..vcan3
    poll_us: 100
  dds:
    base_state: true  # rt/ciid/base_state, as an estimator gives it
sim:
  dt: 0.001
  substeps: 1
  solver: admm
