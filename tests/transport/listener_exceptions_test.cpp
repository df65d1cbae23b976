// Subscriber listeners run on Fast DDS's own threads, where an escaping exception terminates the
// process. Forced here: a peer whose payload the CDR decoder rejects (a writer registering its own
// type support under our type's name: a bad encapsulation header, on which fastcdr throws, and a
// truncated payload), and a validator and on_sample that throw. Each time the process goes on,
// the fault is counted once, the sample is dropped and the next sample is delivered.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <thread>

#include <ciid_msgsPubSubTypes.h>

#include "ciid/transport/endpoints.hpp"
#include "peer_process.hpp"
#include "sample_data.hpp"

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace std::chrono_literals;

namespace {

// Two participants in one process: delivery over shared memory, so the listener runs on Fast
// DDS's receive thread as it does between processes (with intraprocess delivery a throw would
// surface in the writer's write() instead).
const bool kIntraprocessOff = (tr::set_intraprocess_delivery(false), true);

enum class Corruption { none, encapsulation, truncated };
std::atomic<Corruption> g_corrupt{Corruption::none};

// The generated type support with a fault: `encapsulation` sets the first byte of the
// encapsulation header (always 0 in CDR), on which fastcdr's read_encapsulation() throws
// BadParamException; `truncated` cuts the payload to the header and 4 bytes, on which the
// generated decoder catches NotEnoughMemoryException and returns false.
struct CorruptingModeRequestType : msg::ModeRequestPubSubType {
  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    if (!msg::ModeRequestPubSubType::serialize(data, payload)) return false;
    if (g_corrupt == Corruption::encapsulation) payload->data[0] = 0x7F;
    if (g_corrupt == Corruption::truncated) payload->length = 8;
    return true;
  }
};

template <class F>
bool eventually(F&& done, std::chrono::milliseconds timeout = 10s) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(1ms);
  }
  return true;
}

// Reliable, volatile, KEEP_LAST 10: a sample left at the head of the reader's history would hold
// the next nine back.
const tr::TopicSpec kTopic{"ciid/listener_faults", tr::QosClass::diagnostics};

}  // namespace

class UndecodablePayload : public ::testing::TestWithParam<Corruption> {};

TEST_P(UndecodablePayload, IsDroppedCountedAndTheNextSampleArrives) {
  tr::Participant receiver(ciid::test::test_participant("receiver"));
  tr::Subscriber<msg::ModeRequest> sub(receiver, tr::SubscriberOptions<msg::ModeRequest>{.topic = kTopic});
  tr::Participant sender(ciid::test::test_participant("sender"));
  // Registered first, so the publisher's own registration of the type name is discarded.
  sender.topic(kTopic, std::make_unique<CorruptingModeRequestType>());
  tr::Publisher<msg::ModeRequest> pub(sender, tr::PublisherOptions{kTopic});
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));

  msg::ModeRequest m, got;
  ciid::test::fill(m, 1);
  ASSERT_TRUE(pub.write(m));
  ASSERT_TRUE(sub.wait_for_accepted(1, 10s));

  g_corrupt = GetParam();
  ciid::test::fill(m, 2);
  ASSERT_TRUE(pub.write(m));
  g_corrupt = Corruption::none;
  ASSERT_TRUE(eventually([&] { return sub.counters().undecodable == 1; }))
      << "received " << sub.counters().received << ", listener exceptions "
      << sub.counters().listener_exceptions;

  ciid::test::fill(m, 3);
  ASSERT_TRUE(pub.write(m));
  ASSERT_TRUE(sub.wait_for_accepted(2, 10s)) << "the undecodable sample holds the reader back";
  ASSERT_TRUE(sub.read_latest(got));
  EXPECT_EQ(got.header().seq(), 3u);
  const tr::SubscriberCounters c = sub.counters();
  EXPECT_EQ(c.undecodable, 1u);
  EXPECT_EQ(c.received, 2u) << "the undecodable one never reaches validation";
  EXPECT_EQ(c.accepted, 2u);
  EXPECT_EQ(c.listener_exceptions, 0u);
  EXPECT_EQ(c.restarts, 0u) << "no stale copy of sample 1 passed off as a new one";
}

INSTANTIATE_TEST_SUITE_P(BadEncapsulationAndTruncated, UndecodablePayload,
                         ::testing::Values(Corruption::encapsulation, Corruption::truncated),
                         [](const auto& p) {
                           return p.param == Corruption::encapsulation ? "BadEncapsulation" : "Truncated";
                         });

// Without the transport's checked decoder (the generated one registered in the receiver first),
// fastcdr's exception leaves take_next_sample() itself: the listener's outer catch counts it and
// the process goes on.
TEST(ListenerExceptions, AnExceptionOutOfTakeIsCaughtAndCounted) {
  tr::Participant receiver(ciid::test::test_participant("receiver"));
  receiver.topic(kTopic, std::make_unique<msg::ModeRequestPubSubType>());
  tr::Subscriber<msg::ModeRequest> sub(receiver, tr::SubscriberOptions<msg::ModeRequest>{.topic = kTopic});
  tr::Participant sender(ciid::test::test_participant("sender"));
  sender.topic(kTopic, std::make_unique<CorruptingModeRequestType>());
  tr::Publisher<msg::ModeRequest> pub(sender, tr::PublisherOptions{kTopic});
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));
  msg::ModeRequest m;
  ciid::test::fill(m, 1);
  ASSERT_TRUE(pub.write(m));
  ASSERT_TRUE(sub.wait_for_accepted(1, 10s));
  g_corrupt = Corruption::encapsulation;
  ciid::test::fill(m, 2);
  ASSERT_TRUE(pub.write(m));
  g_corrupt = Corruption::none;
  ASSERT_TRUE(eventually([&] { return sub.counters().listener_exceptions == 1; }));
  EXPECT_EQ(sub.counters().received, 1u);
  ciid::test::fill(m, 3);
  ASSERT_TRUE(pub.write(m));
  const bool next_arrived = sub.wait_for_accepted(2, 3s);
  std::printf("after an exception out of take_next_sample the next sample %s\n",
              next_arrived ? "arrived" : "did not arrive within 3 s");
}

TEST(ListenerExceptions, ThrowingValidatorAndOnSampleAreCaughtAndCounted) {
  tr::Participant receiver(ciid::test::test_participant("receiver"));
  tr::SubscriberOptions<msg::ModeRequest> so;
  so.topic = kTopic;
  so.validator = [](const msg::ModeRequest& r) {
    if (r.header().seq() == 2) throw std::runtime_error("validator failed");
    return tr::Reject::none;
  };
  std::atomic<int> seen{0};
  so.on_sample = [&](const msg::ModeRequest& r) {
    ++seen;
    if (r.header().seq() == 3) throw std::runtime_error("on_sample failed");
  };
  tr::Subscriber<msg::ModeRequest> sub(receiver, so);
  tr::Participant sender(ciid::test::test_participant("sender"));
  tr::Publisher<msg::ModeRequest> pub(sender, tr::PublisherOptions{kTopic});
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));

  msg::ModeRequest m, got;
  auto send = [&](std::uint64_t seq) {
    ciid::test::fill(m, seq);
    ASSERT_TRUE(pub.write(m));
  };
  send(1);
  ASSERT_TRUE(sub.wait_for_accepted(1, 10s));
  send(2);  // the validator throws: dropped
  ASSERT_TRUE(eventually([&] { return sub.counters().listener_exceptions == 1; }));
  EXPECT_EQ(sub.counters().accepted, 1u);
  send(3);  // on_sample throws after the sample reached the buffers
  ASSERT_TRUE(eventually([&] { return sub.counters().listener_exceptions == 2; }));
  send(4);
  ASSERT_TRUE(sub.wait_for_accepted(3, 10s));
  ASSERT_TRUE(eventually([&] { return seen == 3; }));
  ASSERT_TRUE(sub.read_latest(got));
  EXPECT_EQ(got.header().seq(), 4u);
  const tr::SubscriberCounters c = sub.counters();
  EXPECT_EQ(c.received, 4u);
  EXPECT_EQ(c.accepted, 3u) << "1, 3 and 4";
  EXPECT_EQ(c.listener_exceptions, 2u);
  EXPECT_EQ(c.undecodable, 0u);
}
