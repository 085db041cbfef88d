// Lock-step coordination in one process: a player, a relay (in -> mid) and a combiner
// (mid + in -> out), each node on its own thread, and a sink. After every step the graph
// must have finished everything the played message caused.
#include <gtest/gtest.h>

#include <atomic>
#include <future>
#include <mutex>
#include <thread>

#include "graph.pb.h"
#include "header.pb.h"
#include "modelcap/graph/lockstep.hpp"
#include "modelcap/graph/master.hpp"
#include "modelcap/graph/node.hpp"

namespace modelcap {
namespace {


NodeOptions opts(const std::string& name, const std::string& master) {
  NodeOptions o;
  o.name = name;
  o.masterAddress = master;
  o.handleSignals = false;
  o.quiet = true;
  o.useSimTime = true;
  return o;
}

TEST(Lockstep, EveryStepCompletesTheWholeCausalTree) {
  MasterThread master;
  std::atomic<bool> stop{false};
  std::mutex m;
  std::vector<uint64_t> outputs;  // seq of each /out, in arrival order
  std::atomic<int> ready{0};

  std::thread relay([&] {
    Node node(opts("relay", master.address()));
    auto pub = node.advertise<msgs::Header>("/mid");
    auto sub = node.subscribe<msgs::Header>("/in", [&](const msgs::Header& h, const MessageInfo&) {
      msgs::Header out = h;
      out.set_frame_id("relayed");
      (void)pub->publish(out);
    });
    ++ready;
    node.spinUntil([&] { return stop.load(); }, 60000);
  });
  std::thread combiner([&] {
    Node node(opts("combiner", master.address()));
    auto pub = node.advertise<msgs::Header>("/out");
    std::map<uint64_t, int> seen;
    auto onAny = [&](const msgs::Header& h, const MessageInfo&) {
      if (++seen[h.seq()] == 2) {  // both inputs of this frame arrived
        msgs::Header out;
        out.set_seq(h.seq());
        (void)pub->publish(out);
      }
    };
    auto a = node.subscribe<msgs::Header>("/mid", onAny);
    auto b = node.subscribe<msgs::Header>("/in", onAny);
    ++ready;
    node.spinUntil([&] { return stop.load(); }, 60000);
  });
  std::thread sink([&] {
    Node node(opts("sink", master.address()));
    auto sub = node.subscribe<msgs::Header>("/out", [&](const msgs::Header& h, const MessageInfo&) {
      std::lock_guard<std::mutex> lock(m);
      outputs.push_back(h.seq());
    });
    ++ready;
    node.spinUntil([&] { return stop.load(); }, 60000);
  });
  while (ready.load() < 3) std::this_thread::yield();

  NodeOptions po = opts("player", master.address());
  po.useSimTime = false;
  Node player(po);
  auto pub = player.advertiseRaw("/in", typeInfoOf<msgs::Header>());
  ASSERT_TRUE(pub.isOk());
  LockstepCoordinator lockstep(player);
  Status ready2 = lockstep.waitForGraph({"/in"}, {"/relay", "/combiner", "/sink"}, 20000);
  ASSERT_TRUE(ready2.isOk()) << ready2.toString();
  for (uint64_t i = 1; i <= 200; ++i) {
    msgs::Header h;
    h.set_seq(i);
    Status s = lockstep.step(*pub, h, 20000);
    ASSERT_TRUE(s.isOk()) << s.toString();
    std::lock_guard<std::mutex> lock(m);
    // Exactly one output per step, and it is there when the step returns.
    ASSERT_EQ(outputs.size(), i);
    ASSERT_EQ(outputs.back(), i);
  }
  // in -> relay, combiner (2 acks); mid -> combiner (1); out -> sink (1): 4 per step.
  EXPECT_EQ(lockstep.stats().acks, 200u * 4u);
  stop = true;
  relay.join();
  combiner.join();
  sink.join();
}

}  // namespace
}  // namespace modelcap
