// Test node: counts Header messages on a topic, checks they arrive in order, optionally
// slowly; prints "ready" once subscribed and "done received=N inorder=B gaps=G" at the end.
#include <chrono>
#include <cstdio>
#include <thread>

#include "graph.pb.h"
#include "header.pb.h"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("listener", "Test subscriber.", argc, argv);
  auto& p = args.params();
  const std::string topic = p.declare("topic", "/chatter", "topic to subscribe");
  const int64_t expect = p.declare("expect", int64_t{10000}, "stop after this many messages");
  const int64_t delayUs = p.declare("delay_us", int64_t{0}, "work per message (slow subscriber)");
  const bool asLog = p.declare("as_log", false, "subscribe as modelcap.msgs.Log");
  const bool progress = p.declare("progress", false, "print a line every 1000 messages");
  const bool showPublisher =
      p.declare("show_publisher", false, "print the sender's advertised endpoints once");
  if (auto exit = args.finish()) return *exit;
  modelcap::Node node(args.nodeOptions());
  int64_t received = 0;
  uint64_t last = 0;
  bool inOrder = true;
  modelcap::Result<modelcap::Subscription> sub = modelcap::Subscription();
  if (asLog) {
    sub = node.subscribe<modelcap::msgs::Log>(
        topic, [&](const modelcap::msgs::Log&, const modelcap::MessageInfo&) { ++received; });
  } else {
    sub = node.subscribe<modelcap::msgs::Header>(
        topic, [&](const modelcap::msgs::Header& h, const modelcap::MessageInfo& info) {
          if (showPublisher && received == 0) {
            std::printf("publisher tcp=%s host_id=%s\n",
                        info.publisher ? info.publisher->tcp_endpoint().c_str() : "?",
                        info.publisher ? info.publisher->host_id().c_str() : "?");
            std::fflush(stdout);
          }
          if (h.seq() != last + 1) inOrder = false;
          last = h.seq();
          ++received;
          if (progress && received % 1000 == 0) {
            std::printf("progress %lld\n", static_cast<long long>(received));
            std::fflush(stdout);
          }
          if (delayUs > 0) std::this_thread::sleep_for(std::chrono::microseconds(delayUs));
        });
  }
  if (!sub) return 1;
  std::printf("ready\n");
  std::fflush(stdout);
  // Done when every expected message arrived or was counted lost.
  while (node.ok() && received + static_cast<int64_t>(sub->counters().gaps) < expect)
    node.spinOnce(100);
  auto c = sub->counters();
  std::printf("done received=%lld inorder=%d gaps=%llu type_errors=%llu\n",
              static_cast<long long>(received), inOrder ? 1 : 0,
              static_cast<unsigned long long>(c.gaps),
              static_cast<unsigned long long>(c.typeErrors));
  std::fflush(stdout);
  return 0;
}
