// `ciid monitor`: live terminal view of the daemon's diagnostics (loop rate, period jitter,
// overruns, wake-up latency, tick and solve time, iterations, residuals, contact modes and forces),
// redrawn a few times a second; Ctrl-C exits cleanly.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <sstream>
#include <thread>

#include "command_registry.hpp"
#include "transport_common.hpp"

namespace {

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace std::chrono_literals;

struct MonitorArgs {
  ciid::cli::DdsOptions dds;
  double refresh_hz = 4.0;
  bool once = false;
};

const char* contact_mode(std::uint8_t m) {
  switch (m) {
    case msg::CONTACT_NONE:
      return "-";
    case msg::CONTACT_BREAK:
      return "break";
    case msg::CONTACT_STICK:
      return "stick";
    case msg::CONTACT_SLIDE:
      return "slide";
  }
  return "?";
}

std::string render(const msg::Diagnostics& d, const tr::SubscriberCounters& c, double age_s) {
  char line[256];
  std::ostringstream o;
  const char* mode = tr::mode_name(d.mode());
  std::snprintf(line, sizeof line,
                "ciid monitor  mode %-8s  ticks %llu  overruns %llu  (sample %.2f s old)\n",
                mode ? mode : "?", static_cast<unsigned long long>(d.ticks()),
                static_cast<unsigned long long>(d.overruns()), age_s);
  o << line;
  std::snprintf(line, sizeof line,
                "loop     %8.2f Hz   period mean %7.1f  min %7.1f  max %7.1f  jitter %6.1f us\n", d.rate_hz(),
                d.period_mean_us(), d.period_min_us(), d.period_max_us(), d.period_jitter_us());
  o << line;
  std::snprintf(line, sizeof line, "wake-up  p50 %7.1f  p99 %7.1f  max %7.1f us\n", d.wakeup_latency_p50_us(),
                d.wakeup_latency_p99_us(), d.wakeup_latency_max_us());
  o << line;
  std::snprintf(line, sizeof line, "tick     p50 %7.1f  p99 %7.1f  max %7.1f us\n", d.tick_duration_p50_us(),
                d.tick_duration_p99_us(), d.tick_duration_max_us());
  o << line;
  std::snprintf(line, sizeof line,
                "solve    p50 %7.1f  p99 %7.1f  max %7.1f us   status %u  iterations %u inner / %u outer\n",
                d.solve_time_p50_us(), d.solve_time_p99_us(), d.solve_time_max_us(), d.solver_status(),
                d.inner_iterations(), d.outer_iterations());
  o << line;
  std::snprintf(line, sizeof line, "residual primal %.2e  dual %.2e  complementarity %.2e\n",
                d.primal_residual(), d.dual_residual(), d.complementarity());
  o << line;
  std::snprintf(line, sizeof line, "input    rejected %llu  lost %llu  listener exceptions %llu\n",
                static_cast<unsigned long long>(d.samples_rejected()),
                static_cast<unsigned long long>(d.samples_lost()),
                static_cast<unsigned long long>(d.listener_exceptions()));
  o << line;
  const std::uint32_t nc = std::min<std::uint32_t>(d.n_contacts(), msg::MAX_CONTACTS);
  o << "contacts " << nc << "\n";
  for (std::uint32_t i = 0; i < nc; ++i) {
    const auto& f = d.contact_force()[i];
    std::snprintf(line, sizeof line, "  %2u %-6s  f = (%8.2f, %8.2f, %8.2f) N\n", i,
                  contact_mode(d.contact_mode()[i]), f[0], f[1], f[2]);
    o << line;
  }
  if (c.lost || c.rejected) {
    std::snprintf(line, sizeof line, "(monitor: %llu diagnostics samples lost, %llu rejected)\n",
                  static_cast<unsigned long long>(c.lost), static_cast<unsigned long long>(c.rejected));
    o << line;
  }
  return o.str();
}

void run_monitor(const MonitorArgs& a) {
  ciid::cli::install_interrupt_handler();
  auto participant = ciid::cli::make_participant(a.dds, "ciid-monitor");
  tr::Subscriber<msg::Diagnostics> diag(participant);
  if (!diag.wait_for_matched(1, ciid::cli::wait_time(a.dds)))
    ciid::cli::nobody_there("monitor", "publisher", diag.topic_name(), a.dds);
  const bool tty = isatty(STDOUT_FILENO);
  const auto period = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::duration<double>(1.0 / a.refresh_hz));
  auto next = std::chrono::steady_clock::now();
  bool warned = false;
  while (!ciid::cli::interrupted()) {
    const bool any = diag.has_sample();  // before update(): a sample accepted by then is taken
    diag.update();
    if (any) {
      const double age = static_cast<double>(tr::monotonic_ns() - diag.last_accept_ns()) * 1e-9;
      // On a terminal redraw in place; otherwise (a pipe, a test) print frames one after another.
      if (tty) std::cout << "\x1b[H\x1b[2J";
      std::cout << render(diag.latest(), diag.counters(), age) << (tty ? "" : "\n") << std::flush;
      if (a.once) return;
    } else if (!warned && std::chrono::steady_clock::now() > next + ciid::cli::wait_time(a.dds)) {
      std::cerr << "ciid monitor: a publisher is matched but has sent no diagnostics yet\n";
      warned = true;
    }
    next += period;
    while (!ciid::cli::interrupted() && std::chrono::steady_clock::now() < next)
      std::this_thread::sleep_for(10ms);
  }
  if (tty) std::cout << "\n";
}

void add_monitor_command(CLI::App& app) {
  auto args = std::make_shared<MonitorArgs>();
  auto* cmd =
      app.add_subcommand("monitor", "Live view of the daemon's loop and solver diagnostics (Ctrl-C to quit)");
  cmd->add_option("--refresh", args->refresh_hz, "Redraws per second (default 4)")
      ->check(CLI::Range(0.5, 50.0));
  cmd->add_flag("--once", args->once, "Print one view once a sample arrived, then exit");
  ciid::cli::add_dds_options(cmd, args->dds);
  cmd->callback([args] { run_monitor(*args); });
}
const ciid::cli::Registrar registrar{"monitor", &add_monitor_command};

}  // namespace
