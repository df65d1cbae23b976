// Two processes on this machine (shared memory and UDP on 127.0.0.1 only, the default profile):
// every type crosses and comes back intact; a late joiner gets the last target; 1 kHz for 10 s is
// counted; SIGKILL of a publisher is seen through liveliness and a restarted one is matched again.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>

#include "ciid/transport/endpoints.hpp"
#include "peer_process.hpp"
#include "sample_data.hpp"

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using ciid::test::PeerProcess;
using namespace std::chrono_literals;

namespace {

PeerProcess spawn_peer(const std::string& role, const std::string& count = "") {
  std::vector<std::string> args{TRANSPORT_PEER, role, std::to_string(ciid::test::test_domain()),
                                ciid::test::test_namespace()};
  if (!count.empty()) args.push_back(count);
  return PeerProcess(std::move(args));
}

// Sends one sample of T to the echo peer and expects it back unchanged on echo/<name>.
template <class T>
void expect_round_trip(tr::Participant& p, const std::string& echo_name, std::uint64_t seq) {
  SCOPED_TRACE(echo_name);
  tr::SubscriberOptions<T> back_options;
  back_options.topic = tr::TopicSpec{echo_name, tr::TopicOf<T>::spec.qos};
  tr::Subscriber<T> back(p, back_options);
  tr::Publisher<T> out(p);
  ASSERT_TRUE(out.wait_for_matched(1, 10s));
  ASSERT_TRUE(back.wait_for_matched(1, 10s));
  T sent;
  ciid::test::fill(sent, seq);
  // Stream topics are best effort: resend until the echo comes back (normally the first time).
  bool got = false;
  for (int attempt = 0; attempt < 50 && !got; ++attempt) {
    ASSERT_TRUE(out.write(sent));
    got = back.wait_for_accepted(1, 100ms);
  }
  ASSERT_TRUE(got) << "no echo";
  T received;
  ASSERT_TRUE(back.read_latest(received));
  EXPECT_TRUE(received == sent);
  EXPECT_EQ(received.header().seq(), seq);
  EXPECT_EQ(back.counters().rejected, 0u);
}

}  // namespace

TEST(Loopback, EveryTypeCrossesTwoProcessesAndComesBackIntact) {
  tr::Participant p(ciid::test::test_participant("loopback_test"));
  auto peer = spawn_peer("echo");
  ASSERT_TRUE(peer.wait_for_line("ready", 40s));
  expect_round_trip<msg::RobotState>(p, "echo/state", 11);
  expect_round_trip<msg::BaseStateStamped>(p, "echo/base_state", 12);
  expect_round_trip<msg::MotorCommand>(p, "echo/command", 13);
  expect_round_trip<msg::Trace>(p, "echo/trace", 14);
  expect_round_trip<msg::TaskTargets>(p, "echo/targets", 15);
  expect_round_trip<msg::ModeRequest>(p, "echo/mode", 16);
  expect_round_trip<msg::Diagnostics>(p, "echo/diagnostics", 17);
}

TEST(Loopback, LateJoinerReceivesTheLastTargetAndMode) {
  auto peer = spawn_peer("latch");
  ASSERT_TRUE(peer.wait_for_line("ready", 40s));
  // The subscriber exists only after both targets were written: TRANSIENT_LOCAL KEEP_LAST 1 must
  // deliver the second one, and only it.
  tr::Participant p(ciid::test::test_participant("loopback_test"));
  tr::Subscriber<msg::TaskTargets> targets(p);
  tr::Subscriber<msg::ModeRequest> mode(p);
  ASSERT_TRUE(targets.wait_for_accepted(1, 10s));
  ASSERT_TRUE(mode.wait_for_accepted(1, 10s));
  msg::TaskTargets t;
  ASSERT_TRUE(targets.read_latest(t));
  msg::TaskTargets expected;
  ciid::test::fill(expected, 2);
  EXPECT_TRUE(t == expected);
  EXPECT_EQ(t.header().seq(), 2u);
  EXPECT_EQ(targets.counters().accepted, 1u);
  msg::ModeRequest m;
  ASSERT_TRUE(mode.read_latest(m));
  EXPECT_EQ(m.mode(), msg::MODE_HOLD);
  EXPECT_EQ(tr::get_name(m.source()), "test");
}

TEST(Loopback, StateAt1kHzFor10SecondsIsCountedWithoutLoss) {
  tr::Participant p(ciid::test::test_participant("loopback_test"));
  tr::Subscriber<msg::RobotState> state(p);
  // How late a 1 ms sleeper in this process wakes: with the sender's own figure, it tells an idle
  // machine from one so loaded that no user-space thread is scheduled in time.
  std::atomic<bool> stop{false};
  std::atomic<long long> late_max_us{0};
  std::thread probe([&] {
    while (!stop) {
      const auto t0 = std::chrono::steady_clock::now();
      std::this_thread::sleep_for(1ms);
      const auto late =
          std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() - t0 - 1ms)
              .count();
      if (late > late_max_us) late_max_us = late;
    }
  });
  auto peer = spawn_peer("stream", "10000");
  ASSERT_TRUE(peer.wait_for_line("ready", 40s));
  auto done = peer.wait_for_line("done", 60s);
  stop = true;
  probe.join();
  ASSERT_TRUE(done);
  unsigned long long published = 0, dropped = 0;
  long long sender_late_us = 0;
  ASSERT_EQ(std::sscanf(done->c_str(), "done published=%llu dropped=%llu late_max_us=%lld", &published,
                        &dropped, &sender_late_us),
            3);
  EXPECT_EQ(peer.wait(), 0);
  const auto c = state.counters();
  const long long worst_late_us = std::max(sender_late_us, late_max_us.load());
  const bool idle = worst_late_us < 5000;
  std::printf(
      "1 kHz x 10 s: published %llu, dropped at the handoff %llu, received %llu, lost %llu (DDS sample-lost "
      "%llu); worst wake-up lateness %lld us (%s)\n",
      published, dropped, static_cast<unsigned long long>(c.received),
      static_cast<unsigned long long>(c.lost), static_cast<unsigned long long>(c.dds_lost), worst_late_us,
      idle ? "idle machine" : "loaded machine");
  EXPECT_EQ(published + dropped, 10000u);  // every publish() written or counted
  EXPECT_EQ(c.rejected, 0u);
  // Every sample is received or counted lost (a gap in seq); only the very last ones could vanish
  // uncounted, having no successor.
  // Samples dropped at the handoff never got a seq on the wire, so they too show as gaps.
  EXPECT_LE(c.received + c.lost, published + dropped);
  EXPECT_GE(c.received + c.lost + 10, published + dropped);
  if (idle) {
    // Measured here when idle: none lost (writer depth 100, data-sharing). 0.1% of room keeps the
    // test meaningful without flaking on one late wake-up.
    EXPECT_EQ(dropped, 0u);
    EXPECT_LE(c.lost, published / 1000);
  } else {
    // With load average ~12 on 2 cores (8 builds at once) 1.9-2.6% were lost here: threads were
    // not scheduled for tens of ms. Then only gross failure is an error.
    EXPECT_LE(c.lost + dropped, published / 10);
  }
}

TEST(Loopback, SigkillIsSeenAsLivelinessLostAndARestartedPublisherIsMatchedAgain) {
  tr::Participant p(ciid::test::test_participant("loopback_test"));
  tr::Subscriber<msg::RobotState> state(p);
  {
    auto first = spawn_peer("stream", "0");
    ASSERT_TRUE(first.wait_for_line("ready", 40s));
    ASSERT_TRUE(state.wait_for_accepted(100, 10s));
    ASSERT_EQ(state.alive_writers(), 1u);
    const auto killed_at = std::chrono::steady_clock::now();
    first.signal(SIGKILL);
    first.wait();
    // AUTOMATIC liveliness with a 500 ms lease: the reader must notice within about the lease.
    bool lost = false;
    while (std::chrono::steady_clock::now() - killed_at < 5s) {
      if (state.counters().liveliness_lost >= 1 && state.alive_writers() == 0) {
        lost = true;
        break;
      }
      std::this_thread::sleep_for(5ms);
    }
    const auto detect_ms =
        std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - killed_at)
            .count();
    ASSERT_TRUE(lost) << "liveliness not lost after SIGKILL";
    std::printf("liveliness lost %lld ms after SIGKILL (lease 500 ms)\n", static_cast<long long>(detect_ms));
    EXPECT_LE(detect_ms, 1000);
  }
  // The killed process left its shared-memory files behind; a new publisher must still be matched
  // and heard.
  int stale = 0;
  for (const auto& e : std::filesystem::directory_iterator("/dev/shm"))
    if (e.path().filename().string().rfind("fast", 0) == 0) ++stale;
  std::printf("/dev/shm fast* files present before restart: %d\n", stale);
  const auto before = state.counters().accepted;
  auto second = spawn_peer("stream", "0");
  ASSERT_TRUE(second.wait_for_line("ready", 40s));
  ASSERT_TRUE(state.wait_for_accepted(before + 100, 10s));
  EXPECT_EQ(state.alive_writers(), 1u);
  EXPECT_GE(state.counters().restarts, 1u);
  msg::RobotState s;
  ASSERT_TRUE(state.read_latest(s));
  EXPECT_EQ(s.joints().n(), 12u);
}
