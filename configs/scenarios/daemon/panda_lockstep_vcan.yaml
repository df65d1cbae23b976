# panda_lockstep.yaml with the motors on SocketCAN: `ciid scenario franka_sanding --can` (in the
# QEMU guest of scripts/run-can-tests.sh here). ciidd drives the MIT drivers ciid-sim emulates on
# vcan0..vcan2 (configs/hw/panda_vcan_buses.yaml: the same joints, buses, ids and motor models,
# so the ranges below are those models': CubeMars AK80-64 on the shoulder and elbow, Mini Cheetah
# on the wrist) and takes the tick marker and the simulator's contacts from rt/ciid/base_state.
# The command limits are the Panda's (URDF efforts 87 / 12 N·m), below the motors' torque ranges.
# ciid scenario fills in the controller file, the DDS domain, the trace readers and the
# scheduled-target wait, as for panda_lockstep.yaml.
robot:
  model: ../../robots/panda/panda.urdf
io:
  mode: can
  reply_timeout_us: 600
loop:
  rate_hz: 1000
  priority: 0               # SCHED_OTHER: lockstep waits on the simulator, not on deadlines
  cpu: -1
  require_realtime: false
  lock_memory: false
  stack_prefault_kb: 256
lockstep:
  enabled: true
  timeout_ms: 10000         # the QEMU guest under a loaded host stalls for more than 1 s
  start_timeout_s: 30
  trace_readers: 1
  activate_at_tick: 0
targets:
  queue: 64                 # scheduled targets held until their tick
dds:
  domain: 0
  namespace: ""
motors:
  - {joint: panda_joint1, bus: vcan0, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 8, ranges: {p: [-12.5, 12.5], v: 8.0, kp: 500.0, kd: 5.0, t: 144.0}, limits: {tau: 87.0}}
  - {joint: panda_joint2, bus: vcan0, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 8, ranges: {p: [-12.5, 12.5], v: 8.0, kp: 500.0, kd: 5.0, t: 144.0}, limits: {tau: 87.0}}
  - {joint: panda_joint3, bus: vcan1, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 8, ranges: {p: [-12.5, 12.5], v: 8.0, kp: 500.0, kd: 5.0, t: 144.0}, limits: {tau: 87.0}}
  - {joint: panda_joint4, bus: vcan1, can_id: 4, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 8, ranges: {p: [-12.5, 12.5], v: 8.0, kp: 500.0, kd: 5.0, t: 144.0}, limits: {tau: 87.0}}
  - {joint: panda_joint5, bus: vcan2, can_id: 5, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 6, ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}, limits: {tau: 12.0}}
  - {joint: panda_joint6, bus: vcan2, can_id: 6, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 6, ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}, limits: {tau: 12.0}}
  - {joint: panda_joint7, bus: vcan2, can_id: 7, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     reply_bytes: 6, ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}, limits: {tau: 12.0}}
controller:
  type: qpcc
  file: ../../controllers/panda_sanding.yaml
  kp: 0                   # pure feed-forward torque
  kd: 0
safety:
  damping_time_s: 2.0
  hold_timeout_s: 0
  motor_silent_ticks: 10
  state_deadline_ms: 5
  solver_failure_ticks: 5
  joint_limit_margin: 0.05
  target_timeout_ms: 200
  reactions:
    target_lost: hold
systemd:
  notify: false
  status_period_s: 1.0
shutdown:
  timeout_s: 5.0
