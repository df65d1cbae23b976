#include "can_frontend.hpp"

#include <linux/can.h>
#include <linux/can/error.h>

#include <algorithm>

#include "ciid/common/config_error.hpp"
#include "ciid/hw/config.hpp"
#include "ciid/hw/emulated_motor.hpp"
#include "ciid/hw/mit_protocol.hpp"

namespace ciid::sim {

namespace {
bool is_can_fault(FaultType t) {
  return t == FaultType::kMotorSilent || t == FaultType::kDropFrames || t == FaultType::kCorruptFrames ||
         t == FaultType::kBusOff || t == FaultType::kErrorPassive;
}
}  // namespace

CanFrontend::CanFrontend(const dynamics::Model& model, const std::filesystem::path& hw_config,
                         const std::vector<FaultSpec>& faults, const std::string& scene_file)
    : qoff_(model.joint_q_offset()), voff_(model.joint_v_offset()) {
  const hw::HwConfig cfg = hw::load_hw_config(hw_config);
  robot_ = std::make_unique<hw::EmulatedRobot>(cfg);
  const int nj = model.nv - voff_;
  motor_of_joint_.assign(static_cast<std::size_t>(nj), -1);
  for (int k = 0; k < nj; ++k) {
    const std::size_t m = robot_->index_of(model.joint_names[static_cast<std::size_t>(k)]);
    if (m < robot_->motor_count()) motor_of_joint_[static_cast<std::size_t>(k)] = static_cast<int>(m);
  }
  // Per-bus id tables (the same routing as EmulatedBus's, which is private to it).
  const std::size_t nb = robot_->bus_count();
  by_id_.resize(nb);
  bus_first_motor_.resize(nb);
  std::size_t first = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    by_id_[b].fill(-1);
    hw::EmulatedBus& bus = robot_->bus(b);
    for (std::size_t i = 0; i < bus.motor_count(); ++i)
      by_id_[b][bus.motor(i).config().can_id & 0x7FFu] = static_cast<std::int16_t>(i);
    bus_first_motor_[b] = first;
    first += bus.motor_count();
    std::uint8_t bad = 1;  // the first motor id (1..255) not on this bus, for bad_data replies
    while (bad < 0xFF && by_id_[b][bad] >= 0) ++bad;
    bad_id_.push_back(bad);
  }
  motor_faults_.resize(robot_->motor_count());
  commands_in_.assign(robot_->motor_count(), 0);
  commands_mark_.assign(robot_->motor_count(), 0);
  bus_faults_.resize(nb);
  bus_prev_.resize(nb);

  // Resolve the CAN faults' targets: a joint (its motor), a bus interface (its motors) or "all".
  for (const FaultSpec& f : faults) {
    if (!is_can_fault(f.type)) continue;
    Resolved r{f, {}, {}};
    for (std::size_t b = 0; b < nb; ++b) {
      const bool whole_bus = f.target == "all" || f.target == robot_->bus(b).can().name();
      for (std::size_t i = 0; i < robot_->bus(b).motor_count(); ++i)
        if (whole_bus || robot_->bus(b).motor(i).config().joint == f.target) {
          r.motors.push_back(bus_first_motor_[b] + i);
          if (std::find(r.buses.begin(), r.buses.end(), b) == r.buses.end()) r.buses.push_back(b);
        }
    }
    if (r.motors.empty() && r.buses.empty())
      throw ConfigError(
          scene_file, f.key + ".target",
          "'" + f.target + "' is no joint with a motor, no bus of " + hw_config.string() + " and not 'all'");
    if ((f.type == FaultType::kBusOff || f.type == FaultType::kErrorPassive) && f.target != "all") {
      bool is_bus = false;
      for (std::size_t b = 0; b < nb; ++b) is_bus = is_bus || f.target == robot_->bus(b).can().name();
      if (!is_bus)
        throw ConfigError(scene_file, f.key + ".target", "bus faults take a bus interface or 'all'");
    }
    faults_.push_back(std::move(r));
    rngs_.push_back(FaultRng{f.seed});
  }
}

CanFrontend::~CanFrontend() = default;

std::size_t CanFrontend::motor_count() const noexcept { return robot_->motor_count(); }

bool CanFrontend::every_motor_commanded() const noexcept {
  for (std::size_t m = 0; m < commands_in_.size(); ++m)
    if (commands_in_[m] == commands_mark_[m]) return false;
  return true;
}

void CanFrontend::mark_commands() noexcept { commands_mark_ = commands_in_; }

void CanFrontend::set_state(const Eigen::VectorXd& q, const Eigen::VectorXd& v) noexcept {
  const int nj = static_cast<int>(motor_of_joint_.size());
  for (int k = 0; k < nj; ++k) {
    const int m = motor_of_joint_[static_cast<std::size_t>(k)];
    if (m >= 0) robot_->motor(static_cast<std::size_t>(m)).set_joint_state(q(qoff_ + k), v(voff_ + k));
  }
}

void CanFrontend::update_faults(double t) noexcept {
  for (MotorFaults& m : motor_faults_) m = MotorFaults{};
  for (BusFaults& b : bus_faults_) b = BusFaults{};
  for (std::size_t k = 0; k < faults_.size(); ++k) {
    const Resolved& r = faults_[k];
    if (!r.spec.active(t)) continue;
    for (std::size_t m : r.motors) {
      MotorFaults& mf = motor_faults_[m];
      switch (r.spec.type) {
        case FaultType::kMotorSilent:
          mf.silent = true;
          break;
        case FaultType::kDropFrames:
          (r.spec.frames == FrameKind::kCommands ? mf.drop_commands : mf.drop_replies) = r.spec.rate;
          mf.drop_rng = static_cast<int>(k);
          break;
        case FaultType::kCorruptFrames:
          mf.corrupt = r.spec.rate;
          mf.corruption = r.spec.corruption;
          mf.corrupt_rng = static_cast<int>(k);
          break;
        default:
          break;
      }
    }
    for (std::size_t b : r.buses) {
      if (r.spec.type == FaultType::kBusOff) bus_faults_[b].bus_off = true;
      if (r.spec.type == FaultType::kErrorPassive) bus_faults_[b].error_passive = true;
    }
  }
  for (std::size_t m = 0; m < motor_faults_.size(); ++m)
    robot_->motor(m).set_silenced(motor_faults_[m].silent);
  // Edges of the bus states: what a host's CAN controller reports through its error frames.
  for (std::size_t b = 0; b < bus_faults_.size(); ++b) {
    const BusFaults now = bus_faults_[b], before = bus_prev_[b];
    if (now.bus_off && !before.bus_off) send_error_frame(b, CAN_ERR_BUSOFF, 0);
    if (!now.bus_off && before.bus_off) send_error_frame(b, CAN_ERR_RESTARTED, 0);
    if (now.error_passive && !before.error_passive)
      send_error_frame(b, CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE | CAN_ERR_CRTL_RX_PASSIVE);
    if (!now.error_passive && before.error_passive) send_error_frame(b, CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE);
    bus_prev_[b] = now;
  }
}

void CanFrontend::send_error_frame(std::size_t b, std::uint32_t cls, std::uint8_t ctrl) noexcept {
  // vcan has no controller, so nothing else would ever produce these; on real CAN the host's own
  // controller does (this frame would then come from the sim's adapter, not the daemon's).
  hw::CanFrame f;
  f.id = CAN_ERR_FLAG | cls;
  f.len = CAN_ERR_DLC;
  f.data[1] = ctrl;
  if (robot_->bus(b).can().write(f) == hw::WriteStatus::ok) ++counters_.error_frames_sent;
}

void CanFrontend::service(std::int64_t now_ns) noexcept {
  for (std::size_t b = 0; b < robot_->bus_count(); ++b) service_bus(b, now_ns);
}

void CanFrontend::service_bus(std::size_t b, std::int64_t now_ns) noexcept {
  constexpr std::size_t kBatch = 16;
  hw::EmulatedBus& bus = robot_->bus(b);
  hw::CanBus& can = bus.can();
  const std::size_t max_batches = (8 * bus.motor_count()) / kBatch + 4;
  for (std::size_t batch = 0; batch < max_batches; ++batch) {
    std::array<hw::CanFrame, kBatch> in, replies;
    std::array<hw::ReadStatus, kBatch> status;
    std::array<std::int64_t, kBatch> stamps;
    std::array<hw::WriteStatus, kBatch> sent;
    const std::size_t n = can.read_batch(in, status, stamps);
    std::size_t nr = 0;
    for (std::size_t k = 0; k < n; ++k) {
      if (status[k] != hw::ReadStatus::frame) continue;
      {
        const std::uint32_t cid = in[k].id & 0x7FFu;
        hw::mit::Special special;
        if (in[k].id == cid && by_id_[b][cid] >= 0 && !hw::mit::is_special(in[k], special))
          ++commands_in_[bus_first_motor_[b] + static_cast<std::size_t>(by_id_[b][cid])];
      }
      // Bus-off: the host's controller is off the bus, so its frames never reach the drivers.
      if (bus_faults_[b].bus_off) {
        ++counters_.frames_bus_off;
        continue;
      }
      const std::uint32_t id = in[k].id & 0x7FFu;
      if (in[k].id != id || by_id_[b][id] < 0) continue;
      const auto local = static_cast<std::size_t>(by_id_[b][id]);
      const std::size_t g = bus_first_motor_[b] + local;
      MotorFaults& mf = motor_faults_[g];
      if (mf.silent) {
        ++counters_.frames_silenced;
        continue;
      }
      if (mf.drop_commands > 0.0 &&
          rngs_[static_cast<std::size_t>(mf.drop_rng)].bernoulli(mf.drop_commands)) {
        ++counters_.commands_dropped;
        continue;
      }
      ++frames_;
      hw::CanFrame& rep = replies[nr];
      if (!bus.motor(local).handle_frame(in[k], now_ns, rep)) continue;
      if (mf.drop_replies > 0.0 && rngs_[static_cast<std::size_t>(mf.drop_rng)].bernoulli(mf.drop_replies)) {
        ++counters_.replies_dropped;
        continue;
      }
      if (mf.corrupt > 0.0 && rngs_[static_cast<std::size_t>(mf.corrupt_rng)].bernoulli(mf.corrupt)) {
        // bad_length: a truncated reply (3 bytes); bad_data: byte 0 names a motor that is not on
        // the bus — the only field of an MIT reply a decoder can check (no CRC, every 12/16-bit
        // code is a valid value). Either way the host must drop the frame and count it.
        if (mf.corruption == Corruption::kBadLength) {
          rep.len = 3;
        } else {
          rep.data[0] = bad_id_[b];
        }
        ++counters_.replies_corrupted;
      }
      ++nr;
    }
    if (nr > 0)
      can.write_batch(std::span<const hw::CanFrame>(replies.data(), nr),
                      std::span<hw::WriteStatus>(sent.data(), nr));
    if (n < kBatch) break;
  }
}

void CanFrontend::torque(std::int64_t now_ns, Eigen::VectorXd& tau) const noexcept {
  const int nj = static_cast<int>(motor_of_joint_.size());
  for (int k = 0; k < nj; ++k) {
    const int m = motor_of_joint_[static_cast<std::size_t>(k)];
    tau(k) = m >= 0 ? robot_->motor(static_cast<std::size_t>(m)).joint_torque(now_ns) : 0.0;
  }
}

}  // namespace ciid::sim
