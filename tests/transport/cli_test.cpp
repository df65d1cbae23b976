// The DDS subcommands of `ciid`, run as separate processes against endpoints in this test.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "ciid/transport/endpoints.hpp"
#include "peer_process.hpp"
#include "sample_data.hpp"

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using ciid::test::PeerProcess;
using namespace std::chrono_literals;

namespace {

PeerProcess ciid_cli(std::vector<std::string> args) {
  std::vector<std::string> all{CIID_CLI};
  all.insert(all.end(), args.begin(), args.end());
  for (std::string extra : {std::string("--domain"), std::to_string(ciid::test::test_domain()),
                            std::string("--namespace"), ciid::test::test_namespace()})
    all.push_back(extra);
  return PeerProcess(std::move(all), true);
}

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("ciid_cli_test_" + std::to_string(getpid()) + "_" + name);
}

// Publishes fill(T, seq) with stamps seq milliseconds apart from a thread until stopped.
template <class T>
class Streamer {
 public:
  Streamer(tr::Participant& p, std::chrono::microseconds period) : pub_(p) {
    thread_ = std::thread([this, period] {
      T s;
      auto next = std::chrono::steady_clock::now();
      for (std::uint64_t seq = 1; !stop_; ++seq) {
        ciid::test::fill(s, seq);
        s.header().stamp_ns(seq * 1'000'000ull);
        pub_.write(s);
        next += period;
        std::this_thread::sleep_until(next);
      }
    });
  }
  ~Streamer() {
    stop_ = true;
    thread_.join();
  }

 private:
  tr::Publisher<T> pub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

TEST(Cli, SubcommandsSayClearlyWhenNobodyIsThere) {
  for (const auto& cmd : {std::vector<std::string>{"echo", "state"},
                          {"monitor"},
                          {"record", "--out", "/dev/null"},
                          {"mode", "hold"},
                          {"target", "--task", "ee", "--position", "1,2,3"}}) {
    std::vector<std::string> args = cmd;
    args.insert(args.end(), {"--wait", "0.3"});
    auto p = ciid_cli(args);
    const std::string out = p.read_all(20s);
    EXPECT_EQ(p.wait_for_exit(10s), 1) << out;
    const bool subscriber_side = cmd[0] == "mode" || cmd[0] == "target";
    EXPECT_NE(out.find(subscriber_side ? "no subscriber on rt/" : "no publisher on rt/"), std::string::npos)
        << out;
    EXPECT_NE(out.find(ciid::test::test_namespace()), std::string::npos) << out;
  }
}

TEST(Cli, ModeRequestReachesTheDaemonSide) {
  tr::Participant p(ciid::test::test_participant("cli_test"));
  tr::Subscriber<msg::ModeRequest> mode(p);
  auto cli = ciid_cli({"mode", "estop"});
  const std::string out = cli.read_all(20s);
  ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  ASSERT_TRUE(mode.wait_for_accepted(1, 5s));
  msg::ModeRequest m;
  ASSERT_TRUE(mode.read_latest(m));
  EXPECT_EQ(m.mode(), msg::MODE_ESTOP);
  EXPECT_EQ(tr::get_name(m.source()).rfind("ciid-cli", 0), 0u);
}

TEST(Cli, TargetFromOptionsAndStreamedWaypoints) {
  tr::Participant p(ciid::test::test_participant("cli_test"));
  tr::SubscriberOptions<msg::TaskTargets> so;
  so.queue = true;
  tr::Subscriber<msg::TaskTargets> targets(p, so);
  {
    auto cli = ciid_cli({"target", "--task", "ee", "--kind", "position", "--position", "0.5,0,0.3", "--kp",
                         "100", "--kd", "20", "--weight", "2"});
    const std::string out = cli.read_all(20s);
    ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  }
  ASSERT_TRUE(targets.wait_for_accepted(1, 5s));
  msg::TaskTargets t;
  ASSERT_TRUE(targets.pop(t));
  ASSERT_EQ(t.n(), 1u);
  EXPECT_EQ(tr::get_name(t.tasks()[0].name()), "ee");
  EXPECT_EQ(t.tasks()[0].kind(), msg::TASK_FRAME_POSITION);
  EXPECT_EQ(t.tasks()[0].position()[0], 0.5);
  EXPECT_EQ(t.tasks()[0].position()[2], 0.3);
  EXPECT_EQ(t.tasks()[0].gains_override(), 1u);
  EXPECT_EQ(t.tasks()[0].kd(), 20.0);

  const auto wp = temp_file("waypoints.yaml");
  {
    std::ofstream f(wp);
    f << "waypoints:\n"
         "  - {t: 0.0, tasks: [{name: base, kind: base-pose, position: [0, 0, 0.30], orientation: [0, 0, 0, "
         "1]}]}\n"
         "  - {t: 0.2, tasks: [{name: base, kind: base-pose, position: [0, 0, 0.35], orientation: [0, 0, 0, "
         "1]}]}\n"
         "  - {t: 0.4, tasks: [{name: base, kind: base-pose, position: [0, 0, 0.40], orientation: [0, 0, 0, "
         "1]},\n"
         "                     {name: feet, kind: force, force: [0, 0, 150], active: false}]}\n";
  }
  auto cli = ciid_cli({"target", "--waypoints", wp.string()});
  const std::string out = cli.read_all(20s);
  ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  ASSERT_TRUE(targets.wait_for_accepted(4, 5s));
  std::vector<msg::TaskTargets> got;
  while (targets.pop(t)) got.push_back(t);
  ASSERT_EQ(got.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(got[i].header().seq(), i + 1);
    EXPECT_DOUBLE_EQ(got[i].tasks()[0].position()[2], 0.30 + 0.05 * static_cast<double>(i));
  }
  EXPECT_EQ(got[2].n(), 2u);
  EXPECT_EQ(got[2].tasks()[1].active(), 0u);
  EXPECT_EQ(got[2].tasks()[1].force()[2], 150.0);
  // Streamed in time: 0.2 s between waypoints (stamps are the sender's monotonic clock).
  const double dt = static_cast<double>(got[2].header().stamp_ns() - got[0].header().stamp_ns()) * 1e-9;
  EXPECT_NEAR(dt, 0.4, 0.1);
  std::filesystem::remove(wp);

  // A bad file is refused with the key named, before anything is sent.
  {
    std::ofstream f(wp);
    f << "waypoints:\n  - {t: 0.0, tasks: [{name: base, kind: jump}]}\n";
  }
  auto bad = ciid_cli({"target", "--waypoints", wp.string()});
  const std::string err = bad.read_all(20s);
  EXPECT_EQ(bad.wait_for_exit(10s), 2) << err;
  EXPECT_NE(err.find("waypoints[0].tasks[0].kind"), std::string::npos) << err;
  std::filesystem::remove(wp);
}

// --at-tick and tick-stamped waypoints go on rt/ciid/target_schedule, every one kept and in order
// (more than the topic's KEEP_LAST 10 at once), each stamped with its daemon tick.
TEST(Cli, ScheduledTargetsCarryTheirTick) {
  tr::Participant p(ciid::test::test_participant("cli_test"));
  tr::SubscriberOptions<msg::TaskTargets> so;
  so.topic = tr::kTargetScheduleTopic;
  so.queue = true;
  tr::Subscriber<msg::TaskTargets> schedule(p, so);
  {
    auto cli = ciid_cli({"target", "--task", "base", "--kind", "base-pose", "--position", "0,0,0.35",
                         "--orientation", "0,0,0,1", "--at-tick", "1500"});
    const std::string out = cli.read_all(20s);
    ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  }
  ASSERT_TRUE(schedule.wait_for_accepted(1, 5s));
  msg::TaskTargets t;
  ASSERT_TRUE(schedule.pop(t));
  EXPECT_EQ(t.apply_at_tick(), 1500u);
  EXPECT_EQ(t.tasks()[0].position()[2], 0.35);

  const auto wp = temp_file("tick_waypoints.yaml");
  constexpr int kWaypoints = 25;
  {
    std::ofstream f(wp);
    f << "waypoints:\n";
    for (int i = 0; i < kWaypoints; ++i)
      f << "  - {tick: " << 100 + 10 * i << ", tasks: [{name: base, kind: base-pose, position: [0, 0, "
        << 0.30 + 0.001 * i << "], orientation: [0, 0, 0, 1]}]}\n";
  }
  auto cli = ciid_cli({"target", "--waypoints", wp.string()});
  const std::string out = cli.read_all(30s);
  ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  ASSERT_TRUE(schedule.wait_for_accepted(1 + kWaypoints, 5s));
  std::vector<msg::TaskTargets> got;
  while (schedule.pop(t)) got.push_back(t);
  ASSERT_EQ(got.size(), static_cast<std::size_t>(kWaypoints));
  for (int i = 0; i < kWaypoints; ++i) {
    EXPECT_EQ(got[i].apply_at_tick(), static_cast<std::uint64_t>(100 + 10 * i));
    EXPECT_DOUBLE_EQ(got[i].tasks()[0].position()[2], 0.30 + 0.001 * i);
  }

  // Mixed stamps, and ticks that do not increase, are refused with the key named.
  for (const auto& [body, key] :
       {std::pair<std::string, std::string>{"  - {tick: 5, tasks: [{name: base}]}\n"
                                            "  - {t: 0.5, tasks: [{name: base}]}\n",
                                            "waypoints[1].tick"},
        {"  - {tick: 5, tasks: [{name: base}]}\n  - {tick: 5, tasks: [{name: base}]}\n", "waypoints[1].tick"},
        {"  - {tick: -3, tasks: [{name: base}]}\n", "waypoints[0].tick"}}) {
    {
      std::ofstream f(wp);
      f << "waypoints:\n" << body;
    }
    auto bad = ciid_cli({"target", "--waypoints", wp.string()});
    const std::string err = bad.read_all(20s);
    EXPECT_EQ(bad.wait_for_exit(10s), 2) << err;
    EXPECT_NE(err.find(key), std::string::npos) << err;
  }
  std::filesystem::remove(wp);
  // A negative tick is refused, not wrapped to one no run reaches.
  const std::uint64_t accepted = schedule.counters().accepted;
  auto negative = ciid_cli({"target", "--task", "base", "--kind", "base-pose", "--position", "0,0,0.35",
                            "--orientation", "0,0,0,1", "--at-tick", "-3"});
  const std::string err = negative.read_all(20s);
  EXPECT_NE(negative.wait_for_exit(10s), 0) << err;
  EXPECT_NE(err.find("--at-tick"), std::string::npos) << err;
  EXPECT_EQ(schedule.counters().accepted, accepted);
}

TEST(Cli, EchoPrintsSamplesAsJson) {
  tr::Participant p(ciid::test::test_participant("cli_test"));
  Streamer<msg::RobotState> state(p, 10ms);
  auto cli = ciid_cli({"echo", "state", "--count", "2"});
  const std::string out = cli.read_all(20s);
  ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  std::istringstream lines(out);
  std::string line;
  int n = 0;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line);
    const std::uint64_t seq = j["header"]["seq"];
    msg::RobotState expected;
    ciid::test::fill(expected, seq);
    EXPECT_EQ(j["n"], 12);
    EXPECT_EQ(j["position"].size(), 12u);
    EXPECT_EQ(j["velocity"][3].get<double>(), expected.joints().velocity()[3]);
    EXPECT_EQ(j["base"]["orientation_xyzw"][3].get<double>(), expected.base().orientation()[3]);
    ++n;
  }
  EXPECT_EQ(n, 2);
}

TEST(Cli, RecordWritesOneCsvRowPerTick) {
  tr::Participant p(ciid::test::test_participant("cli_test"));
  Streamer<msg::Trace> trace(p, 1ms);
  const auto csv = temp_file("trace.csv");
  auto cli = ciid_cli({"record", "--duration", "0.5", "--out", csv.string()});
  const std::string out = cli.read_all(30s);
  ASSERT_EQ(cli.wait_for_exit(10s), 0) << out;
  std::ifstream f(csv);
  std::string header, row;
  ASSERT_TRUE(std::getline(f, header));
  const auto columns = [](const std::string& s) { return std::count(s.begin(), s.end(), ',') + 1; };
  // 13 scalars, q v tau (3 x 12), base (13), 2 tasks x (kind + 7 + 7), 4 contacts x (mode + 3 + 3 + valid).
  EXPECT_EQ(columns(header), 13 + 36 + 13 + 30 + 32);
  std::vector<std::uint64_t> seqs;
  std::string first_row;
  while (std::getline(f, row)) {
    EXPECT_EQ(columns(row), columns(header));
    if (first_row.empty()) first_row = row;
    seqs.push_back(std::stoull(row.substr(0, row.find(','))));
  }
  // Stamps 1 ms apart: 0.5 s of trace is 500 ticks, less any lost in transport (reported).
  unsigned long long rows = 0, lost = 0;
  ASSERT_EQ(std::sscanf(out.c_str(), "recorded %llu ticks to %*s (%llu lost", &rows, &lost), 2) << out;
  EXPECT_EQ(rows, seqs.size());
  EXPECT_EQ(seqs.size() + lost, 500u) << out;
  EXPECT_LE(lost, 50u) << out;
  for (std::size_t i = 1; i < seqs.size(); ++i) EXPECT_GT(seqs[i], seqs[i - 1]);
  // The first row carries the sample's values at full precision: time is seq * 1 ms.
  msg::Trace expected;
  ciid::test::fill(expected, seqs[0]);
  std::istringstream cells(first_row);
  std::string cell;
  std::vector<std::string> v;
  while (std::getline(cells, cell, ',')) v.push_back(cell);
  EXPECT_EQ(std::stod(v[2]), expected.time());
  EXPECT_EQ(std::stod(v[13]), expected.q()[0]);
  std::filesystem::remove(csv);
}

TEST(Cli, MonitorShowsDiagnosticsAndExitsCleanlyOnCtrlC) {
  tr::Participant p(ciid::test::test_participant("cli_test"));
  Streamer<msg::Diagnostics> diag(p, 50ms);
  auto cli = ciid_cli({"monitor", "--refresh", "10"});
  auto first = cli.wait_for_line("ciid monitor", 20s);
  ASSERT_TRUE(first);
  EXPECT_NE(first->find("mode activate"), std::string::npos) << *first;
  const auto loop = cli.wait_for_line("loop", 5s);
  ASSERT_TRUE(loop);
  EXPECT_NE(loop->find("999.50 Hz"), std::string::npos) << *loop;
  EXPECT_TRUE(cli.wait_for_line("   3 stick", 5s));  // the fourth contact, sticking
  cli.signal(SIGINT);
  EXPECT_EQ(cli.wait_for_exit(5s), 0);
}
