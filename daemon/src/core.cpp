#include "ciid/daemon/core.hpp"

#include <stdexcept>

namespace ciid::daemon {

DaemonCore::DaemonCore(CoreSettings settings, RobotIo& io, Controller& controller)
    : io_(io),
      controller_(controller),
      n_(settings.command.size()),
      sm_(settings.state_machine),
      activate_at_tick_(settings.activate_at_tick) {
  if (n_ == 0 || settings.joints.size() != n_)
    throw std::invalid_argument("DaemonCore: one limit set per motor");
  state_.resize(n_);
  monitor_.configure(n_, settings.thresholds, std::move(settings.joints));
  filter_.configure(std::move(settings.command));
  controller_out_.assign(n_, JointCommand{});
  command_.assign(n_, JointCommand{});
}

bool DaemonCore::step(std::int64_t now_ns) noexcept {
  io_.read(now_ns, state_);
  // Local requests (signals, e-stop) first; then one that came over the transport.
  Request request = requests_.take();
  const Request remote = io_.poll_request();
  if (request == Request::kNone) request = remote;
  if (request == Request::kNone && !auto_activated_ && activate_at_tick_ >= 0 &&
      ticks_ >= static_cast<std::uint64_t>(activate_at_tick_) && sm_.mode() == Mode::kConfigured)
    request = Request::kActivate;
  // Every sample due this tick, in order (scheduled ones by tick, then the freshest "now" one):
  // the controller checks each and the last one per task is applied in update().
  while (io_.poll_targets(targets_in_)) controller_.offer_targets(targets_in_, now_ns);

  FaultInputs fi;
  fi.now_ns = now_ns;
  fi.motor_replied = state_.replied;
  fi.state_stamp_ns = state_.stamp_ns;
  // The controller's outcome of the previous tick: a failure is seen one tick after it happened.
  fi.controller_ran = controller_ran_;
  fi.controller_ok = controller_ok_;
  fi.q = state_.q;
  fi.dq = state_.dq;
  fi.tau = state_.tau;
  fi.finite_check = controller_.target_values();
  const bool in_control = sm_.mode() == Mode::kActive || sm_.mode() == Mode::kHold;
  const std::int64_t last_target = controller_.last_target_ns();
  fi.targets_required = in_control && last_target >= 0;
  fi.target_since_ns = last_target > activated_ns_ ? last_target : activated_ns_;
  fi.bus_off = state_.bus_off;
  fi.bus_error_passive = state_.bus_error_passive;
  const FaultSet faults = monitor_.update(fi);

  const StateMachineOutput out = sm_.step({monitor_.all_motors_valid(), faults, request});
  if (out.transitioned && out.mode == Mode::kActive) {
    // A fresh activation: never replay a command from before, start target timing now.
    filter_.clear_last_safe();
    activated_ns_ = now_ns;
    auto_activated_ = true;  // activate_at_tick acts once: never again after a fault and reset
    controller_.activate(state_);
  }

  controller_ran_ = out.source == CommandSource::kController;
  controller_ok_ = true;
  if (controller_ran_) {
    controller_.set_tick(ticks_, now_ns);
    controller_ok_ = controller_.update(state_, out.freeze_targets, controller_out_);
    if (!controller_ok_) ++controller_failures_;
  }
  filter_.apply(out.source, controller_out_, controller_ok_, command_);
  io_.write(command_, out.motors_enabled, out.mode);
  TraceInput tr;
  tr.now_ns = now_ns;
  tr.tick = ticks_;
  tr.mode = out.mode;
  tr.state = &state_;
  tr.command = command_;
  tr.enabled = out.motors_enabled;
  tr.wake_latency_ns = wake_latency_ns_;
  tr.tick_duration_ns = last_tick_duration_ns_;
  tr.lockstep = lockstep_;
  tr.report = controller_ran_ ? controller_.report() : nullptr;
  if (tr.report != nullptr && tr.report->valid) publish_report(*tr.report);
  io_.trace(tr);
  ++ticks_;
  publish(out);
  return !sm_.shutdown_complete();
}

bool DaemonCore::on_tick(const TickInfo& info) noexcept {
  // Lockstep: the tick's time is the lockstep clock (the same every run); the measured wait for
  // the simulator stands in for the wake-up latency.
  lockstep_ = info.lockstep;
  wake_latency_ns_ = info.lockstep ? info.waited_ns : info.wake_ns - info.deadline_ns;
  const bool more = step(info.lockstep ? info.deadline_ns : info.wake_ns);
  last_tick_duration_ns_ = monotonic_now_ns() - info.wake_ns;
  return more;
}

void DaemonCore::publish(const StateMachineOutput& out) noexcept {
  constexpr auto r = std::memory_order_relaxed;
  mode_.store(static_cast<std::uint8_t>(out.mode), r);
  source_.store(static_cast<std::uint8_t>(out.source), r);
  faults_.store(monitor_.current().bits(), r);
  cause_.store(sm_.fault_cause().bits(), r);
  enabled_.store(out.motors_enabled, r);
  all_valid_.store(monitor_.all_motors_valid(), r);
  shutdown_done_.store(sm_.shutdown_complete(), r);
  ticks_pub_.store(ticks_, r);
  rejected_.store(sm_.rejected_requests(), r);
  ctrl_fail_pub_.store(controller_failures_, r);
  tgt_ok_.store(controller_.targets_accepted(), r);
  tgt_bad_.store(controller_.targets_rejected(), r);
  const FilterCounters& fc = filter_.counters();
  clamped_.store(fc.clamped, r);
  nonfinite_.store(fc.nonfinite, r);
  held_.store(fc.held_last_safe, r);
  fallback_.store(fc.damping_fallback, r);
  for (std::size_t i = 0; i < kFaultKindCount; ++i)
    occurrences_[i].store(monitor_.occurrences(static_cast<FaultKind>(i)), r);
  state_age_.store(monitor_.stale().age_ns(), r);
  if (state_.stamp_ns >= 0) state_age_hist_.record(monitor_.stale().age_ns());
}

void DaemonCore::publish_report(const ControllerReport& rep) noexcept {
  constexpr auto r = std::memory_order_relaxed;
  solve_hist_.record(static_cast<std::int64_t>(rep.solve_time_us * 1e3));
  rep_status_.store(rep.status, r);
  rep_solver_.store(rep.solver_status, r);
  if (rep.solver_status < kSolverStatusSlots) {
    auto& count = status_ticks_[rep.solver_status];
    count.store(count.load(r) + 1, r);  // one writer: no read-modify-write needed
  }
  rep_inner_.store(rep.inner_iterations, r);
  rep_outer_.store(rep.outer_iterations, r);
  rep_nc_.store(rep.n_contacts, r);
  rep_primal_.store(rep.primal_residual, r);
  rep_dual_.store(rep.dual_residual, r);
  rep_compl_.store(rep.complementarity, r);
  for (std::size_t c = 0; c < kMaxContacts; ++c) {
    rep_mode_[c].store(static_cast<std::uint8_t>(rep.contact_mode[c]), r);
    for (std::size_t k = 0; k < 3; ++k) rep_impulse_[c][k].store(rep.contact_impulse[c][k], r);
  }
  rep_valid_.store(true, r);
}

CoreDiagnostics DaemonCore::diagnostics() const noexcept {
  constexpr auto r = std::memory_order_relaxed;
  CoreDiagnostics d;
  d.mode = static_cast<Mode>(mode_.load(r));
  d.source = static_cast<CommandSource>(source_.load(r));
  FaultSet f, c;
  const std::uint32_t fb = faults_.load(r), cb = cause_.load(r);
  for (std::size_t i = 0; i < kFaultKindCount; ++i) {
    f.set(static_cast<FaultKind>(i), (fb >> i) & 1u);
    c.set(static_cast<FaultKind>(i), (cb >> i) & 1u);
  }
  d.faults = f;
  d.cause = c;
  d.motors_enabled = enabled_.load(r);
  d.all_motors_valid = all_valid_.load(r);
  d.shutdown_complete = shutdown_done_.load(r);
  d.ticks = ticks_pub_.load(r);
  d.rejected_requests = rejected_.load(r);
  d.controller_failures = ctrl_fail_pub_.load(r);
  d.targets_accepted = tgt_ok_.load(r);
  d.targets_rejected = tgt_bad_.load(r);
  d.filter = {clamped_.load(r), nonfinite_.load(r), held_.load(r), fallback_.load(r)};
  for (std::size_t i = 0; i < kFaultKindCount; ++i) d.occurrences[i] = occurrences_[i].load(r);
  d.state_age_ns = state_age_.load(r);
  SolverSummary& s = d.solver;
  s.valid = rep_valid_.load(r);
  s.status = rep_status_.load(r);
  s.solver_status = rep_solver_.load(r);
  s.inner_iterations = rep_inner_.load(r);
  s.outer_iterations = rep_outer_.load(r);
  s.n_contacts = rep_nc_.load(r);
  s.primal_residual = rep_primal_.load(r);
  s.dual_residual = rep_dual_.load(r);
  s.complementarity = rep_compl_.load(r);
  for (std::size_t k = 0; k < kMaxContacts; ++k) {
    s.contact_mode[k] = rep_mode_[k].load(r);
    for (std::size_t a = 0; a < 3; ++a) s.contact_impulse[k][a] = rep_impulse_[k][a].load(r);
  }
  d.solve_time = solve_hist_.summary();
  for (std::size_t i = 0; i < kSolverStatusSlots; ++i) d.solver_status_ticks[i] = status_ticks_[i].load(r);
  d.state_age = state_age_hist_.summary();
  return d;
}

}  // namespace ciid::daemon
