#pragma once
// The CAN face of ciid-sim: hw's EmulatedRobot (MIT-mode drivers, one device-side socket per bus,
// the drivers' own timeouts) on the buses of a hw layout file; the physics feeds each driver its
// joint state and takes its torque back. Joints of the model without a motor get zero torque.
//
// It also injects the CAN faults of the scene's schedule (ciid/sim/fault.hpp): silenced drivers,
// dropped or corrupted frames, bus-off and error-passive. The buses are serviced here (not by
// EmulatedBus::service) so that a frame can be lost or altered between the socket and the driver.
// Construction is configure time (throws ConfigError); everything else is real-time safe.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "ciid/dynamics/model.hpp"
#include "ciid/sim/fault.hpp"

namespace ciid::hw {
class EmulatedRobot;
class EmulatedMotor;
}  // namespace ciid::hw

namespace ciid::sim {

// What the injected faults did (monotonic counters).
struct CanFaultCounters {
  std::uint64_t commands_dropped = 0;  // command frames the driver never saw
  std::uint64_t replies_dropped = 0;   // replies the driver made that never left
  std::uint64_t replies_corrupted = 0;
  std::uint64_t frames_silenced = 0;  // frames a silenced driver ignored
  std::uint64_t frames_bus_off = 0;   // frames swallowed while their bus was bus-off
  std::uint64_t error_frames_sent = 0;
};

class CanFrontend {
 public:
  // `faults`: the scene's schedule; the CAN ones are resolved here (target = joint, bus interface or
  // "all"), a target naming nothing on the layout is a ConfigError(scene_file, faults[i].target).
  CanFrontend(const dynamics::Model& model, const std::filesystem::path& hw_config,
              const std::vector<FaultSpec>& faults = {}, const std::string& scene_file = "");
  ~CanFrontend();

  // Joint state in (what the drivers' replies carry until the next call). RT-safe.
  void set_state(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept;
  // Applies the fault schedule at sim time t: silences drivers, arms drop/corrupt rates, and on a
  // bus-off / error-passive edge writes the error frame a host controller would report. Call once
  // per physics step. RT-safe.
  void update_faults(double sim_time) noexcept;
  // Answers the frames queued on every bus (non-blocking). Called many times per step, so a reply
  // leaves within the polling interval of its command, as a real driver's does. RT-safe.
  void service(std::int64_t now_ns) noexcept;
  // The drivers' joint torques now (n_joints): zero while disabled or timed out. RT-safe.
  void torque(std::int64_t now_ns, Eigen::VectorXd& tau) const noexcept;
  std::uint64_t frames_handled() const noexcept { return frames_; }
  // Lockstep: true when every motor's socket has delivered a command frame (not a special frame)
  // since the last mark_commands(), whatever an injected fault then did with it. The simulator
  // steps only after that, so the torque of tick k is always tick k's command. RT-safe.
  bool every_motor_commanded() const noexcept;
  void mark_commands() noexcept;
  const CanFaultCounters& fault_counters() const noexcept { return counters_; }
  hw::EmulatedRobot& robot() noexcept { return *robot_; }
  std::size_t motor_count() const noexcept;

 private:
  struct MotorFaults {  // per motor, recomputed by update_faults()
    bool silent = false;
    double drop_commands = 0.0, drop_replies = 0.0, corrupt = 0.0;
    Corruption corruption = Corruption::kBadLength;
    int drop_rng = -1, corrupt_rng = -1;  // index into rngs_ of the fault that set the rate
  };
  struct BusFaults {
    bool bus_off = false, error_passive = false;
  };
  struct Resolved {  // one CAN fault of the schedule, its motors resolved
    FaultSpec spec;
    std::vector<std::size_t> motors;  // global motor indices
    std::vector<std::size_t> buses;
  };
  void service_bus(std::size_t b, std::int64_t now_ns) noexcept;
  void send_error_frame(std::size_t b, std::uint32_t cls, std::uint8_t ctrl) noexcept;

  std::unique_ptr<hw::EmulatedRobot> robot_;
  std::vector<int> motor_of_joint_;  // -1: no motor
  int qoff_, voff_;
  std::uint64_t frames_ = 0;
  std::vector<Resolved> faults_;
  std::vector<FaultRng> rngs_;  // one per entry of faults_
  std::vector<MotorFaults> motor_faults_;
  std::vector<BusFaults> bus_faults_, bus_prev_;
  std::vector<std::size_t> bus_first_motor_;                // global index of each bus's motor 0
  std::vector<std::array<std::int16_t, 0x800>> by_id_;      // per bus: CAN id -> local motor index
  std::vector<std::uint8_t> bad_id_;                        // per bus: a motor id no motor has
  std::vector<std::uint64_t> commands_in_, commands_mark_;  // per motor, see every_motor_commanded()
  CanFaultCounters counters_;
};

}  // namespace ciid::sim
