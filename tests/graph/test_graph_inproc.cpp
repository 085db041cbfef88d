// Nodes and a master inside one test process (each node on its own thread, as nodes are
// thread-confined). Real ZeroMQ sockets on ephemeral ports.
#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <thread>
#include <vector>

#include "blob.pb.h"
#include "graph.pb.h"
#include "header.pb.h"
#include "image.pb.h"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

namespace modelcap {
namespace {


NodeOptions opts(const std::string& name, const std::string& master) {
  NodeOptions o;
  o.name = name;
  o.masterAddress = master;
  o.handleSignals = false;
  o.quiet = true;
  return o;
}

TEST(InProcess, ReliableDeliversEveryMessageFromTheFirst) {
  MasterThread master;
  ASSERT_FALSE(master.address().empty());
  constexpr int kCount = 10000;
  std::promise<void> subscribed;
  std::atomic<int> received{0};
  std::atomic<bool> inOrder{true};
  std::atomic<uint64_t> gaps{0};
  std::thread subscriber([&] {
    Node node(opts("sub", master.address()));
    uint64_t last = 0;
    auto sub = node.subscribe<msgs::Header>("/chatter", [&](const msgs::Header& h, const MessageInfo&) {
      if (h.seq() != last + 1) inOrder = false;
      last = h.seq();
      ++received;
    });
    ASSERT_TRUE(sub.isOk());
    subscribed.set_value();
    node.spinUntil([&] { return received.load() >= kCount; }, 30000);
    gaps = sub->counters().gaps;
  });
  subscribed.get_future().wait();
  {
    Node node(opts("pub", master.address()));
    auto pub = node.advertise<msgs::Header>("/chatter");
    ASSERT_TRUE(pub.isOk());
    for (int i = 1; i <= kCount; ++i) {
      msgs::Header h;
      h.set_seq(static_cast<uint64_t>(i));
      ASSERT_TRUE(pub->publish(h).isOk());
    }
    EXPECT_EQ(pub->counters().sent, static_cast<uint64_t>(kCount));
  }
  subscriber.join();
  EXPECT_EQ(received.load(), kCount);
  EXPECT_TRUE(inOrder.load());
  EXPECT_EQ(gaps.load(), 0u);
}

TEST(InProcess, LatchedMessagesReachLateJoiners) {
  MasterThread master;
  Node pubNode(opts("calib", master.address()));
  auto pub = pubNode.advertise<msgs::Header>("/calibration", QoS::latched(2));
  ASSERT_TRUE(pub.isOk());
  for (int i = 1; i <= 3; ++i) {
    msgs::Header h;
    h.set_seq(static_cast<uint64_t>(i));
    ASSERT_TRUE(pub->publish(h).isOk());
  }
  std::atomic<bool> done{false};
  std::vector<uint64_t> got;
  std::thread late([&] {
    Node node(opts("late", master.address()));
    auto sub = node.subscribe<msgs::Header>("/calibration", [&](const msgs::Header& h, const MessageInfo&) {
      got.push_back(h.seq());
    });
    node.spinUntil([&] { return got.size() >= 2; }, 10000);
    done = true;
  });
  // The publisher's loop answers the late joiner's presence with the history.
  pubNode.spinUntil([&] { return done.load(); }, 15000);
  late.join();
  EXPECT_EQ(got, (std::vector<uint64_t>{2, 3}));
}

TEST(InProcess, WrongTypeIsRefusedAndCounted) {
  MasterThread master;
  std::promise<void> subscribed;
  std::atomic<bool> stop{false};
  std::atomic<int> calls{0};
  std::atomic<uint64_t> typeErrors{0};
  std::thread subscriber([&] {
    Node node(opts("wrong", master.address()));
    auto sub = node.subscribe<msgs::Log>("/chatter", [&](const msgs::Log&, const MessageInfo&) { ++calls; });
    subscribed.set_value();
    node.spinUntil([&] { return sub->counters().typeErrors >= 5 || stop.load(); }, 10000);
    typeErrors = sub->counters().typeErrors;
  });
  subscribed.get_future().wait();
  Node node(opts("pub", master.address()));
  auto pub = node.advertise<msgs::Header>("/chatter");
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(pub->publish(msgs::Header()).isOk());
  subscriber.join();
  EXPECT_EQ(calls.load(), 0);
  EXPECT_EQ(typeErrors.load(), 5u);
}

TEST(InProcess, PublishingAnotherTypeOnARawPublisherFails) {
  MasterThread master;
  Node node(opts("pub", master.address()));
  auto pub = node.advertiseRaw("/x", typeInfoOf<msgs::Header>());
  ASSERT_TRUE(pub.isOk());
  Status s = pub->publish(msgs::Log());
  EXPECT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("carries modelcap.msgs.Header"), std::string::npos);
}

TEST(InProcess, NodeWithoutMasterStartsAndRegistersLater) {
  // Nothing listens at this address when the node starts.
  NodeOptions o = opts("early", "ipc:///tmp/modelcap-test-no-master-" + std::to_string(getpid()));
  o.masterTimeoutMs = 200;
  Node node(o);
  EXPECT_FALSE(node.masterConnected());
  auto pub = node.advertise<msgs::Header>("/t");
  EXPECT_TRUE(pub.isOk());
}

TEST(InProcess, NamespaceAndRemapApplyToTopics) {
  MasterThread master;
  NodeOptions o = opts("cam", master.address());
  o.ns = "/studio_a";
  ASSERT_TRUE(o.remaps.add("/studio_a", "raw:=/studio_a/camera/front/image").isOk());
  Node node(o);
  EXPECT_EQ(node.name(), "/studio_a/cam");
  EXPECT_EQ(*node.resolveTopic("raw"), "/studio_a/camera/front/image");
  EXPECT_EQ(*node.resolveTopic("/clock"), "/clock");
  auto pub = node.advertise<msgs::Header>("raw");
  ASSERT_TRUE(pub.isOk());
  auto g = node.queryGraph();
  ASSERT_TRUE(g.isOk());
  bool found = false;
  for (const auto& t : g->topics()) found |= t.name() == "/studio_a/camera/front/image";
  EXPECT_TRUE(found);
}

TEST(InProcess, SlowBestEffortSubscriberSkipsToTheNewest) {
  MasterThread master;
  std::promise<void> connected;
  std::atomic<uint64_t> newest{0};
  std::atomic<int> handled{0};
  std::atomic<bool> done{false};
  std::thread subscriber([&] {
    Node node(opts("viewer", master.address()));
    auto sub = node.subscribe<msgs::Header>(
        "/camera/front/image",
        [&](const msgs::Header& h, const MessageInfo&) {
          newest = h.seq();
          ++handled;
          // Work that takes longer than a frame: a reliable topic would fall behind.
          std::this_thread::sleep_for(std::chrono::milliseconds(15));
        },
        QoS::bestEffort(1));
    node.spinUntil([&] { return sub->connectedPublishers() == 1; }, 10000);
    connected.set_value();
    node.spinUntil([&] { return done.load(); }, 60000);
  });
  Node node(opts("camera", master.address()));
  auto pub = node.advertise<msgs::Header>("/camera/front/image", QoS::bestEffort(1));
  connected.get_future().wait();
  // A 1 kHz camera streams until the viewer has caught up with frame 100 or later.
  uint64_t sent = 0;
  while (newest.load() < 100 && sent < 20000) {
    msgs::Header h;
    h.set_seq(++sent);
    ASSERT_TRUE(pub->publish(h).isOk());  // never blocks on the slow subscriber
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  done = true;
  subscriber.join();
  EXPECT_GE(newest.load(), 100u);
  // The viewer handled far fewer frames than were sent: stale ones were skipped, so what it
  // shows stays recent instead of falling further behind with every frame.
  EXPECT_LT(handled.load(), static_cast<int>(sent / 2));
}

// Large messages through a send buffer of a few frames: the publisher waits for room
// instead of queueing them all, and nothing is lost or reordered.
TEST(InProcess, LargeMessagesThroughASmallSendBufferAllArrive) {
  MasterThread master;
  constexpr int kCount = 200;
  const std::string payload(256 * 1024, 'p');
  std::promise<void> subscribed;
  std::atomic<int> received{0};
  std::atomic<bool> intact{true};
  std::atomic<uint64_t> gaps{0};
  std::thread subscriber([&] {
    Node node(opts("big_sub", master.address()));
    uint64_t last = 0;
    auto sub = node.subscribe<msgs::Header>("/big", [&](const msgs::Header& h, const MessageInfo&) {
      if (h.seq() != last + 1 || h.frame_id() != payload) intact = false;
      last = h.seq();
      ++received;
    });
    ASSERT_TRUE(sub.isOk());
    subscribed.set_value();
    node.spinUntil([&] { return received.load() >= kCount; }, 60000);
    gaps = sub->counters().gaps;
  });
  subscribed.get_future().wait();
  {
    NodeOptions o = opts("big_pub", master.address());
    o.sendBufferBytes = 1u << 20;  // three frames of 256 KiB
    Node node(o);
    auto pub = node.advertise<msgs::Header>("/big");
    ASSERT_TRUE(pub.isOk());
    msgs::Header h;
    h.set_frame_id(payload);
    for (int i = 1; i <= kCount; ++i) {
      h.set_seq(static_cast<uint64_t>(i));
      ASSERT_TRUE(pub->publish(h).isOk());
    }
  }
  subscriber.join();
  EXPECT_EQ(received.load(), kCount);
  EXPECT_TRUE(intact.load());
  EXPECT_EQ(gaps.load(), 0u);
}

// A large payload published from the caller's buffer and read where it arrived: the
// borrowing subscriber gets the bytes outside the message, an ordinary one inside it.
TEST(InProcess, LargeBytesFieldsTravelOutsideTheMessage) {
  MasterThread master;
  constexpr int kCount = 20;
  std::string payload(1u << 20, 'q');
  for (size_t i = 0; i < payload.size(); i += 4096) payload[i] = static_cast<char>('a' + i / 4096 % 26);
  std::promise<void> subscribed;
  std::atomic<int> borrowedOk{0}, copiedOk{0}, got{0};
  std::thread subscriber([&] {
    // The publisher waits for this promise: it is kept whatever happens below.
    struct Ready {
      std::promise<void>& p;
      bool set = false;
      void now() {
        if (!set) p.set_value();
        set = true;
      }
      ~Ready() { now(); }
    } ready{subscribed};
    Node node(opts("img_sub", master.address()));
    auto borrowing = node.subscribe<msgs::Image>(
        "/camera/front/image",
        [&](const msgs::Image& m, const MessageInfo& info) {
          const std::string_view data = info.borrowedBytes(msgs::Image::kDataFieldNumber);
          if (m.data().empty() && data == payload && m.encoding() == "bgr8" &&
              m.header().seq() == info.seq) {
            ++borrowedOk;
          }
          ++got;
        },
        QoS::reliable(), BorrowBytes{{msgs::Image::kDataFieldNumber}});
    ASSERT_TRUE(borrowing.isOk()) << borrowing.status().message();
    auto copying = node.subscribe<msgs::Image>(
        "/camera/front/image", [&](const msgs::Image& m, const MessageInfo& info) {
          if (m.data() == payload && info.borrowed.empty()) ++copiedOk;
          ++got;
        });
    ASSERT_TRUE(copying.isOk());
    // Only singular bytes fields can be borrowed; the message says which field is wrong.
    auto wrong = node.subscribe<msgs::Image>(
        "/camera/front/image", [](const msgs::Image&, const MessageInfo&) {}, QoS::reliable(),
        BorrowBytes{{msgs::Image::kEncodingFieldNumber}});
    EXPECT_FALSE(wrong.isOk());
    EXPECT_NE(wrong.status().message().find("encoding"), std::string::npos) << wrong.status().message();
    ready.now();
    node.spinUntil([&] { return got.load() >= 2 * kCount; }, 60000);
  });
  subscribed.get_future().wait();
  {
    Node node(opts("img_pub", master.address()));
    auto pub = node.advertise<msgs::Image>("/camera/front/image");
    EXPECT_TRUE(pub.isOk());  // not ASSERT: the subscriber thread is joined below
    if (!pub.isOk()) got = 2 * kCount;  // let it stop
    msgs::Image m;
    m.set_width(512);
    m.set_height(682);
    m.set_encoding("bgr8");
    for (int i = 1; i <= kCount && pub.isOk(); ++i) {
      m.mutable_header()->set_seq(static_cast<uint64_t>(i));
      Status s = pub->publish(m, {{msgs::Image::kDataFieldNumber, payload}});
      EXPECT_TRUE(s.isOk()) << s.message();  // not ASSERT: the subscriber thread is joined below
    }
    // The field may not be both in the message and beside it.
    if (pub.isOk()) {
      m.set_data("x");
      Status both = pub->publish(m, {{msgs::Image::kDataFieldNumber, payload}});
      EXPECT_FALSE(both.isOk());
      EXPECT_NE(both.message().find("clear it in the message"), std::string::npos) << both.message();
      EXPECT_FALSE(pub->publish(m, {{msgs::Image::kWidthFieldNumber, payload}}).isOk());
      EXPECT_EQ(pub->counters().sent, static_cast<uint64_t>(kCount));
    }
  }
  subscriber.join();
  EXPECT_EQ(borrowedOk.load(), kCount);
  EXPECT_EQ(copiedOk.load(), kCount);
}

// A callback that spins the loop (waits for a reply, say) may receive the next message of its
// own subscription inside: that one is parsed into a message of its own, so the outer
// callback's message, and its borrowed bytes, stay what they were.
TEST(InProcess, ANestedDispatchLeavesTheOuterMessageAlone) {
  MasterThread master;
  std::promise<void> subscribed;
  std::atomic<bool> done{false};
  std::vector<std::string> seen;  // subscriber thread only, read after join
  std::thread subscriber([&] {
    Node node(opts("nested_sub", master.address()));
    int depth = 0;
    auto sub = node.subscribe<msgs::Image>(
        "/nested",
        [&](const msgs::Image& m, const MessageInfo& info) {
          const std::string before = m.encoding() + "/" + std::string(info.borrowedBytes(msgs::Image::kDataFieldNumber));
          if (depth++ == 0) {
            // Spin until the second message has been handled inside this callback.
            node.spinUntil([&] { return seen.size() >= 1; }, 20000);
            const std::string after = m.encoding() + "/" + std::string(info.borrowedBytes(msgs::Image::kDataFieldNumber));
            EXPECT_EQ(after, before) << "the nested message overwrote the outer one";
          }
          seen.push_back(before);
          --depth;
          if (seen.size() >= 2) done = true;
        },
        QoS::reliable(), BorrowBytes{{msgs::Image::kDataFieldNumber}});
    EXPECT_TRUE(sub.isOk());
    subscribed.set_value();
    if (sub.isOk()) node.spinUntil([&] { return done.load(); }, 30000);
  });
  subscribed.get_future().wait();
  {
    Node node(opts("nested_pub", master.address()));
    auto pub = node.advertise<msgs::Image>("/nested");
    EXPECT_TRUE(pub.isOk());
    for (const char* enc : {"png", "jpeg"}) {
      msgs::Image m;
      m.set_encoding(enc);
      const std::string data = std::string(enc) + "-data";
      if (pub.isOk()) EXPECT_TRUE(pub->publish(m, {{msgs::Image::kDataFieldNumber, data}}).isOk());
    }
  }
  subscriber.join();
  // The inner (second) message finished first.
  EXPECT_EQ(seen, (std::vector<std::string>{"jpeg/jpeg-data", "png/png-data"}));
}

// A latched history of large messages stays in flight for good; it never blocks publishing,
// even when it is larger than the send buffer.
TEST(InProcess, LatchedLargeMessagesDoNotBlockTheSendBuffer) {
  MasterThread master;
  NodeOptions o = opts("big_latch", master.address());
  o.sendBufferBytes = 512 * 1024;
  o.sendTimeoutMs = 2000;
  Node node(o);
  auto pub = node.advertise<msgs::Header>("/big_latched", QoS::latched(3));
  ASSERT_TRUE(pub.isOk());
  msgs::Header h;
  h.set_frame_id(std::string(256 * 1024, 'l'));
  for (int i = 1; i <= 6; ++i) {
    h.set_seq(static_cast<uint64_t>(i));
    ASSERT_TRUE(pub->publish(h).isOk()) << "message " << i;
  }
  std::atomic<bool> done{false};
  std::vector<uint64_t> got;
  std::thread late([&] {
    Node sub(opts("big_late", master.address()));
    auto s = sub.subscribe<msgs::Header>("/big_latched", [&](const msgs::Header& m, const MessageInfo&) {
      got.push_back(m.seq());
    }, QoS::latched(3));
    ASSERT_TRUE(s.isOk());
    sub.spinUntil([&] { return got.size() >= 3; }, 20000);
    done = true;
  });
  node.spinUntil([&] { return done.load(); }, 30000);
  late.join();
  EXPECT_EQ(got, (std::vector<uint64_t>{4, 5, 6}));
}

// A publisher outside the loop's poll set (not latched) still sees subscribers come and go.
TEST(InProcess, PublisherCountsSubscribersThatComeAndGo) {
  MasterThread master;
  Node pubNode(opts("counted", master.address()));
  auto pub = pubNode.advertise<msgs::Header>("/counted");
  ASSERT_TRUE(pub.isOk());
  EXPECT_EQ(pub->connectedSubscribers(), 0u);
  std::promise<void> subscribed;
  std::promise<void> leave;
  std::thread subscriber([&] {
    Node node(opts("counter", master.address()));
    auto sub = node.subscribe<msgs::Header>("/counted", [](const msgs::Header&, const MessageInfo&) {});
    ASSERT_TRUE(sub.isOk());
    node.spinUntil([&] { return sub->connectedPublishers() == 1; }, 10000);
    subscribed.set_value();
    leave.get_future().wait();
  });
  subscribed.get_future().wait();
  EXPECT_TRUE(pubNode.spinUntil([&] { return pub->connectedSubscribers() == 1; }, 10000));
  leave.set_value();
  subscriber.join();
  EXPECT_TRUE(pubNode.spinUntil([&] { return pub->connectedSubscribers() == 0; }, 10000));
}

TEST(NodeArgs, ParsesFlagsAndParameters) {
  const char* argv[] = {"modelcap-x", "--name", "seg", "--ns", "/a", "--param", "gain=2",
                        "-r", "in:=/b/in"};
  NodeArgs args("x", "test", 9, argv);
  EXPECT_EQ(args.params().declare("gain", 1.0, "g"), 2.0);
  EXPECT_FALSE(args.finish().has_value());
  EXPECT_EQ(args.nodeOptions().name, "seg");
  EXPECT_EQ(args.nodeOptions().remaps.apply("/a/in"), "/b/in");
}

TEST(NodeArgs, UnknownParameterIsAnErrorAtStart) {
  const char* argv[] = {"modelcap-x", "--param", "gian=2"};
  NodeArgs args("x", "test", 3, argv);
  (void)args.params().declare("gain", 1.0, "g");
  auto exit = args.finish();
  ASSERT_TRUE(exit.has_value());
  EXPECT_EQ(*exit, 2);
}

}  // namespace
}  // namespace modelcap
