#pragma once
// `ciid-sim --config SCENE.yaml` without --offline: the scene in real time, facing a daemon.
// Physics is paced by CLOCK_MONOTONIC absolute deadlines at the scene's Δt (clock_nanosleep with
// TIMER_ABSTIME); a late step is not made up by a burst: the loop skips to the next slot and counts
// an overrun. The interfaces emulated are set by the scene's `interfaces:` section (docs/scenes.md):
// DDS robot state + motor commands (dds_frontend), and/or MIT-mode motor drivers on CAN buses
// (can_frontend), the base state over DDS.
//
// Lockstep (RealtimeOptions::lockstep, `ciid-sim --lockstep`): no wall clock. The simulator
// publishes the state of tick 0, then for each tick k waits for the daemon's command of tick k
// (MotorCommand.tick), applies it for one 1 ms tick of physics and publishes the state of tick
// k + 1. Deterministic: the same scene and the same commands give the same states bit for bit.
// With the motors on CAN the command over DDS is only the tick marker; the emulated drivers answer
// the frames while the simulator waits for it, so their replies carry the state of the tick the
// command was computed on (the daemon's joint state is one tick older than its base state, as
// with real drivers).
#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace ciid::sim {

struct RealtimeOptions {
  std::string config;                  // scene YAML
  std::vector<std::string> overrides;  // --set key=value
  std::optional<double> duration;      // run length: wall clock; lockstep: simulated. Unset: until a signal
  bool lockstep = false;
  // Lockstep: give up (return) after this long without a command for the current tick; 0: never.
  double lockstep_timeout = 0.0;
  // Called on the loop's thread right before the first and right after the last real-time step
  // (tests count allocations between them). Not called from inside the loop.
  void (*on_loop_enter)() = nullptr;
  void (*on_loop_exit)() = nullptr;
};

struct RealtimeReport {
  std::uint64_t steps = 0;
  std::uint64_t overruns = 0;          // slots skipped because a step finished past its deadline
  std::uint64_t states_published = 0;  // RobotState samples handed to the transport
  std::uint64_t commands_applied = 0;  // steps that applied a fresh (non-timed-out) command
  std::uint64_t command_timeouts = 0;  // steps at zero torque because the command was too old
  std::uint64_t steps_failed = 0;
  std::uint64_t ticks = 0;                 // lockstep: daemon ticks answered
  std::uint64_t state_resends = 0;         // lockstep: states sent again while waiting for a command
  bool lockstep_gave_up = false;           // lockstep: lockstep_timeout passed without a command
  std::uint64_t can_commands_missing = 0;  // lockstep over CAN: ticks stepped without every motor's frame
  double wall_time_s = 0.0;
};

// Configure time throws ciid::ConfigError. Returns when `stop` becomes true (set from a signal
// handler) or the duration has elapsed.
RealtimeReport run_realtime(const RealtimeOptions& options, const std::atomic<bool>& stop);

}  // namespace ciid::sim
