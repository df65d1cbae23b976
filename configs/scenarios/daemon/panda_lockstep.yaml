# ciidd for the Panda scenarios in lockstep with ciid-sim (`ciid scenario franka_sanding
# --processes`; docs/daemon.md "Lockstep"). ciid scenario fills in the controller file (the
# scenario's generated controller.yaml), the DDS domain, the trace readers and the scheduled-target
# wait. The motors entries give the command limits (URDF efforts 87 / 12 N·m); over DDS the CAN
# fields only name the joints' drivers.
robot:
  model: ../../robots/panda/panda.urdf
io:
  mode: dds
loop:
  rate_hz: 1000
  priority: 0               # SCHED_OTHER: lockstep waits on the simulator, not on deadlines
  cpu: -1
  require_realtime: false
  lock_memory: false
  stack_prefault_kb: 256
lockstep:
  enabled: true
  timeout_ms: 1000
  start_timeout_s: 30
  trace_readers: 1
  activate_at_tick: 0
targets:
  queue: 64                 # scheduled targets held until their tick
dds:
  domain: 0
  namespace: ""
motors:
  - {joint: panda_joint1, bus: can0, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 87.0}}
  - {joint: panda_joint2, bus: can0, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 87.0}}
  - {joint: panda_joint3, bus: can0, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 87.0}}
  - {joint: panda_joint4, bus: can1, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 87.0}}
  - {joint: panda_joint5, bus: can1, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 12.0}}
  - {joint: panda_joint6, bus: can1, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 12.0}}
  - {joint: panda_joint7, bus: can2, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.0,
     ranges: {p: [-12.5, 12.5], v: 10.0, kp: 500.0, kd: 5.0, t: 12.0}}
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
