# go2_qpcc.yaml in lockstep with ciid-sim (docs/daemon.md "Lockstep"): the loop waits for the
# simulator's state of each tick instead of the wall clock, activates by itself at tick 0 and waits
# for one trace reader (`ciid record`) before tick 0, so a run is recorded from its first tick and
# the same run twice gives the same trace. Real-time settings are off: lockstep does not pace by
# the clock. This one drives the motors on vcan0..vcan3 (configs/hw/go2_vcan_buses.yaml, the
# emulated drivers of ciid-sim) and takes the base state from rt/ciid/base_state; pair it with
#   ciid-sim --config tests/integration/go2_stand_vcan.yaml --lockstep
robot:
  model: ../robots/go2/go2.urdf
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
  timeout_ms: 10000         # longest wait for one tick's state; past it: overrun + lockstep timeout
                            # (10 s: the QEMU guest under a loaded host stalls for more than 1 s)
  start_timeout_s: 30       # wait for the simulator and the trace readers before tick 0
  trace_readers: 1          # tick 0 waits for one `ciid record`; 0 to start without one
  activate_at_tick: 0       # activate without a mode request (deterministic)
dds:
  domain: 0
  namespace: ""          # topics rt/ciid/...; set one per robot on a shared domain
motors:
  - {joint: FL_hip_joint, bus: vcan0, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FL_thigh_joint, bus: vcan0, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FL_calf_joint, bus: vcan0, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FR_hip_joint, bus: vcan1, can_id: 1, protocol: mit, direction: -1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FR_thigh_joint, bus: vcan1, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: FR_calf_joint, bus: vcan1, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RL_hip_joint, bus: vcan2, can_id: 1, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RL_thigh_joint, bus: vcan2, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RL_calf_joint, bus: vcan2, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RR_hip_joint, bus: vcan3, can_id: 1, protocol: mit, direction: -1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RR_thigh_joint, bus: vcan3, can_id: 2, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 1.5,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
  - {joint: RR_calf_joint, bus: vcan3, can_id: 3, protocol: mit, direction: 1, offset: 0.0, gear_ratio: 2.6,
     ranges: {p: [-12.5, 12.5], v: 65.0, kp: 500.0, kd: 5.0, t: 18.0}}
controller:
  type: qpcc
  file: ../controllers/go2_standing_daemon.yaml   # tasks, gains, solver, URDF, environment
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
  notify: false
  status_period_s: 1.0
shutdown:
  timeout_s: 5.0
