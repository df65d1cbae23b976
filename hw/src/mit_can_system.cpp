// MotorSystem over SocketCAN with the MIT-mode protocol, and the per-tick bus scheduler:
// send every motor's frame on every bus, then collect replies with ppoll() until the absolute
// deadline, mark each motor fresh or missed, and latch a fault after N misses in a row.
#include <poll.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <ctime>
#include <string>
#include <utility>
#include <vector>

#include "ciid/common/config_error.hpp"
#include "ciid/hw/joint_map.hpp"
#include "ciid/hw/mit_protocol.hpp"
#include "ciid/hw/motor_system.hpp"

namespace ciid::hw {

namespace {

enum class FrameKind : std::uint8_t { cyclic, enter, exit, zero };

struct Motor {
  MotorConfig cfg;
  JointCommand cmd;
  bool has_cmd = false;   // a valid command was set since enable()
  bool awaiting = false;  // this tick's frame went out and its reply has not come yet
  JointState state;
  MotorHealth health;
};

struct Bus {
  explicit Bus(CanBus b) : can(std::move(b)) {}
  CanBus can;
  std::vector<std::size_t> motors;        // indices into MitCanSystem::motors_
  std::array<std::int16_t, 256> by_id{};  // reply byte 0 -> motor index, -1 = not on this bus
  std::uint64_t unknown = 0, bad = 0;
  // Per-tick scratch, sized at configure time.
  std::vector<CanFrame> tx;
  std::vector<WriteStatus> tx_status;
};

// Frames read per recvmmsg() call.
constexpr std::size_t kRxBatch = 16;

std::vector<CanBus> open_buses(const HwConfig& cfg) {
  validate(cfg);
  std::vector<CanBus> buses;
  buses.reserve(cfg.buses.size());
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
    const BusConfig& bc = cfg.buses[b];
    const std::array<std::uint32_t, 1> ids{bc.reply_can_id};
    CanBusOptions opt;
    opt.interface = bc.interface;
    opt.fd = bc.fd;
    opt.rcvbuf_bytes = bc.rcvbuf_bytes;
    opt.accept_ids = ids;
    try {
      buses.emplace_back(CanBus(opt));
    } catch (const ConfigError& e) {
      throw ConfigError(cfg.source, "buses[" + std::to_string(b) + "].interface", e.what());
    }
  }
  return buses;
}

class MitCanSystem final : public MotorSystem {
 public:
  MitCanSystem(const HwConfig& cfg, std::vector<CanBus> cans)
      : fault_after_(static_cast<std::uint32_t>(cfg.fault_after_misses)) {
    validate(cfg);
    if (cans.size() != cfg.buses.size())
      throw ConfigError(
          cfg.source, "buses",
          std::to_string(cfg.buses.size()) + " buses configured, " + std::to_string(cans.size()) + " given");
    buses_.reserve(cfg.buses.size());
    for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
      const BusConfig& bc = cfg.buses[b];
      buses_.emplace_back(std::move(cans[b]));
      Bus& bus = buses_.back();
      bus.by_id.fill(-1);
      for (const MotorConfig& mc : bc.motors) {
        bus.by_id[mc.can_id] = static_cast<std::int16_t>(motors_.size());
        bus.motors.push_back(motors_.size());
        Motor m;
        m.cfg = mc;
        motors_.push_back(m);
      }
    }
    for (Bus& bus : buses_) {
      pollfds_.push_back(pollfd{bus.can.fd(), POLLIN, 0});
      bus.tx.resize(bus.motors.size());
      bus.tx_status.resize(bus.motors.size());
    }
  }

  std::size_t motor_count() const noexcept override { return motors_.size(); }
  const MotorConfig& motor_config(std::size_t i) const noexcept override { return motors_[i].cfg; }
  Lifecycle lifecycle() const noexcept override { return lifecycle_; }

  ExchangeStatus enable(Clock::time_point deadline) noexcept override {
    for (Motor& m : motors_) m.has_cmd = false;
    send(FrameKind::enter);
    const ExchangeStatus s = collect_replies(deadline);
    if (s == ExchangeStatus::all_fresh && lifecycle_ == Lifecycle::inactive) lifecycle_ = Lifecycle::active;
    return s;
  }

  ExchangeStatus disable(Clock::time_point deadline) noexcept override {
    send(FrameKind::exit);
    if (lifecycle_ == Lifecycle::active) lifecycle_ = Lifecycle::inactive;
    return collect_replies(deadline);
  }

  ExchangeStatus set_zero_position(Clock::time_point deadline) noexcept override {
    if (lifecycle_ != Lifecycle::inactive) return ExchangeStatus::fault;
    send(FrameKind::zero);
    return collect_replies(deadline);
  }

  bool set_command(std::size_t i, const JointCommand& c) noexcept override {
    Motor& m = motors_[i];
    if (!(std::isfinite(c.q) && std::isfinite(c.qd) && std::isfinite(c.kp) && std::isfinite(c.kd) &&
          std::isfinite(c.tau_ff))) {
      ++m.health.rejected_commands;
      m.has_cmd = false;
      return false;
    }
    m.cmd = c;
    m.has_cmd = true;
    return true;
  }

  ExchangeStatus exchange(Clock::time_point deadline) noexcept override {
    send_commands();
    return collect_replies(deadline);
  }

  void send_commands() noexcept override { send(FrameKind::cyclic); }

  ExchangeStatus collect_replies(Clock::time_point deadline) noexcept override {
    std::size_t pending = 0;
    for (const Motor& m : motors_) pending += m.awaiting ? 1 : 0;
    while (pending > 0) {
      const auto left = deadline - Clock::now();
      if (left <= Clock::duration::zero()) break;
      const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(left).count();
      const timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
      const int r = ::ppoll(pollfds_.data(), pollfds_.size(), &ts, nullptr);
      if (r < 0) {
        if (errno == EINTR) continue;
        break;  // cannot wait: take what has arrived (counted as misses below)
      }
      if (r == 0) break;
      for (std::size_t b = 0; b < buses_.size(); ++b) {
        if (pollfds_[b].revents != 0) pending -= drain(buses_[b]);
      }
    }
    return finish_tick();
  }

  const JointState& state(std::size_t i) const noexcept override { return motors_[i].state; }
  const MotorHealth& health(std::size_t i) const noexcept override { return motors_[i].health; }
  std::size_t bus_count() const noexcept override { return buses_.size(); }
  BusHealth bus_health(std::size_t b) const noexcept override {
    const Bus& bus = buses_[b];
    BusHealth h;
    h.state = bus.can.error_state();
    h.counters = bus.can.counters();
    h.rx_unknown_motor = bus.unknown;
    h.rx_bad_reply = bus.bad;
    return h;
  }

  CanBus& can_bus(std::size_t b) noexcept override { return buses_[b].can; }

  void clear_faults() noexcept override {
    for (Motor& m : motors_) {
      m.health.faulted = false;
      m.health.consecutive_misses = 0;
      m.has_cmd = false;
    }
    lifecycle_ = Lifecycle::inactive;
  }

 private:
  void send(FrameKind kind) noexcept {
    // Replies still queued belong to an earlier tick: consume them now so they cannot pass for
    // answers to the frames about to go out. A bus-off error frame among them latches that bus's
    // motors before their frames are packed.
    for (Bus& bus : buses_) {
      drain(bus);
      latch_if_bus_off(bus);
    }
    for (Motor& m : motors_) {
      m.awaiting = false;
      m.state.fresh = false;
    }
    for (Bus& bus : buses_) {
      for (std::size_t k = 0; k < bus.motors.size(); ++k) {
        const Motor& m = motors_[bus.motors[k]];
        CanFrame& f = bus.tx[k];
        switch (kind) {
          case FrameKind::cyclic:
            pack_cyclic(m, f);
            break;
          case FrameKind::enter:
            mit::pack_special(m.cfg.can_id, mit::Special::enter_motor_mode, f);
            break;
          case FrameKind::exit:
            mit::pack_special(m.cfg.can_id, mit::Special::exit_motor_mode, f);
            break;
          case FrameKind::zero:
            mit::pack_special(m.cfg.can_id, mit::Special::set_zero, f);
            break;
        }
      }
      bus.can.write_batch(bus.tx, bus.tx_status);
      for (std::size_t k = 0; k < bus.motors.size(); ++k) {
        Motor& m = motors_[bus.motors[k]];
        if (bus.tx_status[k] == WriteStatus::ok) {
          m.awaiting = true;
        } else {
          ++m.health.tx_failures;  // not retried: the motor counts as missed this tick
        }
      }
    }
  }

  void pack_cyclic(const Motor& m, CanFrame& f) noexcept {
    mit::Command c;  // zero torque: Kp = Kd = tau = 0, position/velocity irrelevant
    if (lifecycle_ == Lifecycle::active && m.has_cmd && !m.health.faulted) {
      const JointMap& jm = m.cfg.map;
      c.p = motor_position(jm, m.cmd.q);
      c.v = motor_velocity(jm, m.cmd.qd);
      c.kp = motor_gain(jm, m.cmd.kp);
      c.kd = motor_gain(jm, m.cmd.kd);
      c.t = motor_torque(jm, m.cmd.tau_ff);
    }
    mit::pack_command(m.cfg.model.ranges, m.cfg.can_id, c, f);
  }

  // Reads every queued frame of one bus (bounded, so a flooding bus cannot hold the tick);
  // returns how many awaited replies it completed.
  std::size_t drain(Bus& bus) noexcept {
    std::size_t completed = 0;
    const std::size_t max_batches = bus.motors.size() / kRxBatch + 4;
    for (std::size_t batch = 0; batch < max_batches; ++batch) {
      std::array<CanFrame, kRxBatch> frames;
      std::array<ReadStatus, kRxBatch> status;
      std::array<std::int64_t, kRxBatch> stamps;
      const std::size_t n = bus.can.read_batch(frames, status, stamps);
      for (std::size_t k = 0; k < n; ++k) {
        // Error frames and malformed ones are counted by CanBus.
        if (status[k] == ReadStatus::frame && accept(bus, frames[k], stamps[k])) ++completed;
      }
      if (n < kRxBatch) break;
    }
    return completed;
  }

  // Decodes one reply; true when it completed an awaited one.
  bool accept(Bus& bus, const CanFrame& f, std::int64_t t_rx) noexcept {
    if (f.len < 1 || f.id != (f.id & 0x7FFu)) {
      ++bus.bad;
      return false;
    }
    const std::int16_t idx = bus.by_id[f.data[0]];
    if (idx < 0) {
      ++bus.unknown;
      return false;
    }
    Motor& m = motors_[static_cast<std::size_t>(idx)];
    const MotorModel& model = m.cfg.model;
    mit::Reply rep;
    if (mit::unpack_reply(model.ranges, model.reply_is_current, model.reply_bytes, f, rep) !=
        mit::DecodeStatus::ok) {
      ++bus.bad;
      return false;
    }
    if (!m.awaiting) {
      ++m.health.late_replies;
      return false;
    }
    const JointMap& jm = m.cfg.map;
    const double t_motor = model.reply_is_current ? rep.t * model.torque_constant : rep.t;
    m.state.q = joint_position(jm, rep.p);
    m.state.qd = joint_velocity(jm, rep.v);
    m.state.tau = joint_torque(jm, t_motor);
    m.state.has_status = rep.has_status;
    m.state.temperature_c = rep.temperature_c;
    m.state.error_code = rep.error;
    m.state.rx_time_ns = t_rx;
    m.state.fresh = true;
    m.awaiting = false;
    return true;
  }

  // A bus-off controller sends nothing: its motors are unreachable now, not after N ticks. Only
  // they are latched: the other buses still carry the caller's damping and disable.
  void latch_if_bus_off(Bus& bus) noexcept {
    if (bus.can.error_state() != BusErrorState::bus_off) return;
    for (std::size_t i : bus.motors) motors_[i].health.faulted = true;
  }

  ExchangeStatus finish_tick() noexcept {
    bool missed = false;
    bool latched = false;
    for (Bus& bus : buses_) {
      latch_if_bus_off(bus);
      for (std::size_t i : bus.motors) {
        Motor& m = motors_[i];
        m.awaiting = false;
        if (m.state.fresh) {
          m.health.consecutive_misses = 0;
          ++m.health.replies;
        } else {
          missed = true;
          ++m.health.consecutive_misses;
          ++m.health.misses;
          // The backstop for a caller that keeps commanding around a silent motor: every motor.
          if (m.health.consecutive_misses >= fault_after_) {
            m.health.faulted = true;
            lifecycle_ = Lifecycle::fault;
          }
        }
        latched = latched || m.health.faulted;
      }
    }
    if (lifecycle_ == Lifecycle::fault || latched) return ExchangeStatus::fault;
    return missed ? ExchangeStatus::some_missed : ExchangeStatus::all_fresh;
  }

  std::uint32_t fault_after_;
  Lifecycle lifecycle_ = Lifecycle::inactive;
  std::vector<Motor> motors_;
  std::vector<Bus> buses_;
  std::vector<pollfd> pollfds_;
};

}  // namespace

std::unique_ptr<MotorSystem> make_motor_system(const HwConfig& cfg) {
  return std::make_unique<MitCanSystem>(cfg, open_buses(cfg));
}

std::unique_ptr<MotorSystem> make_motor_system_for_testing(const HwConfig& cfg, std::vector<CanBus> buses) {
  return std::make_unique<MitCanSystem>(cfg, std::move(buses));
}

const char* to_string(Lifecycle l) noexcept {
  switch (l) {
    case Lifecycle::inactive:
      return "inactive";
    case Lifecycle::active:
      return "active";
    case Lifecycle::fault:
      return "fault";
  }
  return "?";
}

}  // namespace ciid::hw
