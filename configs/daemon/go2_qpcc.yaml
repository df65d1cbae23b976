# ciidd running the QPCC standing controller on the Go2 (configs/controllers/go2_standing_daemon.yaml);
# otherwise as go2.yaml: 12 MIT-mode motors (4 buses x 3, one leg per bus).
# io.mode dds: joint state, base state and motor commands over DDS (ciid-sim without CAN);
# switch to `can` for the motors on SocketCAN (--set io.mode=can).
# Joint-side limits follow from the motor ranges and gear ratios unless `limits` says otherwise.
robot:
  model: ../robots/go2/go2.urdf
io:
  mode: dds
loop:
  rate_hz: 1000
  priority: 80
  cpu: 1
  require_realtime: false   # true on the robot: refuse to run without SCHED_FIFO
  lock_memory: true
  stack_prefault_kb: 256
dds:
  domain: 0
  namespace: ""          # topics rt/ciid/...; set one per robot on a shared domain
motors:
  - {joint: FL_hip_joint, bus: can0, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FL_thigh_joint, bus: can0, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FL_calf_joint, bus: can0, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FR_hip_joint, bus: can1, can_id: 1, protocol: mit, direction: -1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FR_thigh_joint, bus: can1, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FR_calf_joint, bus: can1, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RL_hip_joint, bus: can2, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RL_thigh_joint, bus: can2, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RL_calf_joint, bus: can2, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RR_hip_joint, bus: can3, can_id: 1, protocol: mit, direction: -1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RR_thigh_joint, bus: can3, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RR_calf_joint, bus: can3, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
controller:
  type: qpcc
  file: ../controllers/go2_standing_daemon.yaml   # tasks, gains, solver, URDF, environment
  # The solve's wall-clock budget per tick (µs; both solves of a tick with joint-limit rows share
  # it). A solve stopped there sends its last iterate (not_converged: use) and the next tick goes
  # on from it (docs/qpcc.md, "Time limit"). Warm Go2 ticks take ~10 µs; a cold one (the first
  # tick, after a reset) up to ~2 ms. Lockstep configs leave it at 0: their runs must repeat.
  solver: {time_limit_us: 500}
  kp: 0                   # joint PD around the measured state: 0 = pure feed-forward torque
  kd: 0
safety:
  damping_time_s: 2.0
  hold_timeout_s: 0         # hold (last target) until resumed or damped
  motor_silent_ticks: 10
  state_deadline_ms: 5
  solver_failure_ticks: 5
  joint_limit_margin: 0.05
  # Off: the standing controller runs on its own targets and `ciid target` sends one latched
  # sample, not a stream. A user streaming targets sets e.g. 200 (ms): no accepted target for
  # that long while active/hold is the target_lost fault, whose reaction follows.
  target_timeout_ms: 0
  reactions:
    target_lost: hold       # or damp (hold keeps the last target)
systemd:
  notify: true
  status_period_s: 1.0
shutdown:
  timeout_s: 5.0
