// Publisher/Subscriber in one process (two participants): bad samples are rejected, counted by
// reason and never reach the loop-side buffer; the loop side reads without allocating; publish()
// goes through the publisher thread; configuration errors name the file and key.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/transport/endpoints.hpp"
#include "peer_process.hpp"
#include "sample_data.hpp"

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace std::chrono_literals;
using tr::Reject;

TEST(Endpoints, BadSamplesAreRejectedCountedAndNeverReachTheLoopBuffer) {
  tr::Participant sender(ciid::test::test_participant("sender"));
  tr::Participant receiver(ciid::test::test_participant("receiver"));
  tr::Limits limits;
  limits.joints = 12;
  limits.max_kp = 500;
  limits.max_kd = 5;
  // Reliable delivery for the test, so each sample surely arrives before the next check; the
  // validation path is the same for every QoS class.
  const tr::TopicSpec topic{"ciid/command_validation", tr::QosClass::latched};
  tr::SubscriberOptions<msg::MotorCommand> sub_options;
  sub_options.topic = topic;
  sub_options.limits = limits;
  tr::Subscriber<msg::MotorCommand> sub(receiver, sub_options);
  tr::Publisher<msg::MotorCommand> pub(sender, tr::PublisherOptions{topic});
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));

  msg::MotorCommand c, loop_side;
  std::uint64_t received = 0;
  auto send = [&](const msg::MotorCommand& s) {
    ASSERT_TRUE(pub.write(s));
    ++received;
    const auto end = std::chrono::steady_clock::now() + 5s;
    while (sub.counters().received < received && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(1ms);
    ASSERT_EQ(sub.counters().received, received);
  };

  ciid::test::fill(c, 1);
  send(c);
  ASSERT_TRUE(sub.read_latest(loop_side));
  EXPECT_EQ(loop_side.header().seq(), 1u);

  struct Bad {
    const char* what;
    Reject reason;
    std::function<void(msg::MotorCommand&)> spoil;
  };
  const std::vector<Bad> bad = {
      {"33 joints", Reject::bad_size, [](auto& s) { s.n(33); }},
      {"wrong robot", Reject::bad_size, [](auto& s) { s.n(7); }},
      {"NaN torque", Reject::non_finite,
       [](auto& s) { s.tau_ff()[4] = std::numeric_limits<double>::quiet_NaN(); }},
      {"Inf velocity", Reject::non_finite,
       [](auto& s) { s.v_des()[0] = -std::numeric_limits<double>::infinity(); }},
      {"negative kp", Reject::out_of_range, [](auto& s) { s.kp()[3] = -1; }},
      {"huge kd", Reject::out_of_range, [](auto& s) { s.kd()[3] = 6; }},
      {"unknown mode", Reject::bad_enum, [](auto& s) { s.mode(77); }},
  };
  std::uint64_t seq = 2;
  for (const auto& b : bad) {
    SCOPED_TRACE(b.what);
    ciid::test::fill(c, seq++);
    b.spoil(c);
    send(c);
    EXPECT_FALSE(sub.read_latest(loop_side)) << "a rejected sample reached the loop buffer";
    EXPECT_EQ(sub.counters().last_reject, b.reason);
  }
  const auto counters = sub.counters();
  EXPECT_EQ(counters.rejected, bad.size());
  EXPECT_EQ(counters.accepted, 1u);
  EXPECT_EQ(counters.rejected_by[static_cast<int>(Reject::bad_size)], 2u);
  EXPECT_EQ(counters.rejected_by[static_cast<int>(Reject::non_finite)], 2u);
  EXPECT_EQ(counters.rejected_by[static_cast<int>(Reject::out_of_range)], 2u);
  EXPECT_EQ(counters.rejected_by[static_cast<int>(Reject::bad_enum)], 1u);
  // The loop still holds the last good sample, and a good one after the bad ones goes through.
  EXPECT_EQ(sub.latest().header().seq(), 1u);
  ciid::test::fill(c, seq);
  send(c);
  ASSERT_TRUE(sub.read_latest(loop_side));
  EXPECT_EQ(loop_side.header().seq(), seq);
  EXPECT_TRUE(loop_side == c);
}

TEST(Endpoints, LoopSideReadsAndPublishesWithoutAllocating) {
  tr::Participant a(ciid::test::test_participant("a"));
  tr::Participant b(ciid::test::test_participant("b"));
  tr::Subscriber<msg::RobotState> state(b);
  tr::Publisher<msg::RobotState> pub(a);
  tr::Publisher<msg::Trace> trace(b);
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(state.wait_for_matched(1, 10s));
  msg::RobotState s;
  ciid::test::fill(s, 1);
  // Best effort: the writer may see the match before the reader's data path is ready; resend.
  bool got = false;
  for (int attempt = 0; attempt < 50 && !got; ++attempt) {
    ASSERT_TRUE(pub.write(s));
    got = state.wait_for_accepted(1, 100ms);
  }
  ASSERT_TRUE(got);
  msg::Trace t;
  ciid::test::fill(t, 1);
  std::size_t allocations = 0;
  std::uint64_t reads = 0;
  {
    // What one tick does with the transport: read the state, publish the trace, look at counters.
    ciid::test::AllocationScope scope;
    for (int tick = 0; tick < 1000; ++tick) {
      if (state.read_latest(s)) ++reads;
      state.update();
      t.header().seq(static_cast<std::uint64_t>(tick) + 2);
      trace.publish(t);
      (void)state.counters();
      (void)trace.counters();
      (void)state.last_accept_ns();
    }
    allocations = scope.count();
  }
  EXPECT_GE(reads, 1u);  // a late resend may arrive during the loop and be read too
  EXPECT_EQ(allocations, 0u);
  EXPECT_TRUE(trace.flush(5s));
  const auto c = trace.counters();
  EXPECT_EQ(c.published + c.dropped, 1000u);  // every publish written or counted as dropped
}

TEST(Endpoints, PublishGoesThroughThePublisherThreadInOrder) {
  tr::Participant a(ciid::test::test_participant("a"));
  tr::Participant b(ciid::test::test_participant("b"));
  const tr::TopicSpec topic{"ciid/diagnostics_order", tr::QosClass::diagnostics};
  tr::SubscriberOptions<msg::Diagnostics> sub_options;
  sub_options.topic = topic;
  sub_options.queue = true;
  tr::Subscriber<msg::Diagnostics> sub(b, sub_options);
  tr::Publisher<msg::Diagnostics> pub(a, tr::PublisherOptions{topic});
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));
  msg::Diagnostics d;
  for (std::uint64_t seq = 1; seq <= 50; ++seq) {
    ciid::test::fill(d, seq);
    ASSERT_TRUE(pub.publish(d));
    std::this_thread::sleep_for(1ms);  // a 1 kHz-like producer, not a burst beyond the ring
  }
  ASSERT_TRUE(pub.flush(5s));
  ASSERT_TRUE(sub.wait_for_accepted(50, 10s));
  std::uint64_t expect = 1;
  while (sub.pop(d)) EXPECT_EQ(d.header().seq(), expect++);
  EXPECT_EQ(expect, 51u);
  EXPECT_EQ(sub.counters().lost, 0u);
}

// The schedule topic's class: samples written before the reader matched the writer still arrive,
// in order (a VOLATILE reader matching late acknowledges them without delivering them).
TEST(Endpoints, QueuedSamplesWrittenBeforeTheReaderMatchedStillArrive) {
  EXPECT_EQ(tr::kTargetScheduleTopic.qos, tr::QosClass::queued);
  tr::Participant a(ciid::test::test_participant("a"));
  tr::Participant b(ciid::test::test_participant("b"));
  const tr::TopicSpec topic{"ciid/queued_late_reader", tr::QosClass::queued};
  tr::Publisher<msg::TaskTargets> pub(a, tr::PublisherOptions{topic});
  msg::TaskTargets t;
  constexpr std::uint64_t kWritten = 8;  // fewer than the history's 10: all are kept
  for (std::uint64_t seq = 1; seq <= kWritten; ++seq) {
    t.header().seq(seq);
    t.apply_at_tick(100 * seq);
    ASSERT_TRUE(pub.write(t));
  }
  tr::SubscriberOptions<msg::TaskTargets> sub_options;
  sub_options.topic = topic;
  sub_options.queue = true;
  tr::Subscriber<msg::TaskTargets> sub(b, sub_options);
  ASSERT_TRUE(sub.wait_for_accepted(kWritten, 10s));
  std::uint64_t expect = 1;
  while (sub.pop(t)) {
    EXPECT_EQ(t.header().seq(), expect);
    EXPECT_EQ(t.apply_at_tick(), 100 * expect);
    ++expect;
  }
  EXPECT_EQ(expect, kWritten + 1);
}

TEST(Endpoints, ProfileErrorsNameFileAndKey) {
  tr::ParticipantOptions o = ciid::test::test_participant("bad");
  o.profile_file = "/nonexistent/profile.xml";
  try {
    tr::Participant p(o);
    FAIL() << "expected ConfigError";
  } catch (const ciid::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/profile.xml"), std::string::npos) << e.what();
  }
  // A valid file without the requested participant profile.
  const auto path =
      std::filesystem::temp_directory_path() / ("ciid_profile_" + std::to_string(getpid()) + ".xml");
  {
    std::ofstream f(path);
    f << R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles>
<participant profile_name="other"><rtps><name>x</name></rtps></participant>
</profiles></dds>)";
  }
  o.profile_file = path.string();
  try {
    tr::Participant p(o);
    FAIL() << "expected ConfigError";
  } catch (const ciid::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("ciid_participant"), std::string::npos) << e.what();
  }
  o.domain = 300;
  o.profile_file.clear();
  EXPECT_THROW(tr::Participant p(o), ciid::ConfigError);
  std::filesystem::remove(path);
}

TEST(Endpoints, EightParticipantsOnOneDomainAllFindEachOther) {
  // With loopback-only initial peers, Fast DDS reaches participant ids 0..maxInitialPeersRange-1;
  // the default of 4 left a fifth process (daemon, sim, and three CLI tools) undiscovered.
  std::vector<std::unique_ptr<tr::Participant>> participants;
  std::vector<std::unique_ptr<tr::Subscriber<msg::RobotState>>> subscribers;
  for (int i = 0; i < 7; ++i) {
    participants.push_back(std::make_unique<tr::Participant>(ciid::test::test_participant("many")));
    subscribers.push_back(std::make_unique<tr::Subscriber<msg::RobotState>>(*participants.back()));
  }
  tr::Participant last(ciid::test::test_participant("last"));
  tr::Publisher<msg::RobotState> pub(last);
  EXPECT_TRUE(pub.wait_for_matched(7, 20s)) << "matched " << pub.matched() << " of 7";
}
