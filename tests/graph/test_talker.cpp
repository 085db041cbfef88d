// Test node: publishes --count messages the moment it starts (or at --rate), then exits.
#include <chrono>
#include <cstdio>
#include <thread>

#include "graph.pb.h"
#include "header.pb.h"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("talker", "Test publisher.", argc, argv);
  auto& p = args.params();
  const std::string topic = p.declare("topic", "/chatter", "topic to publish");
  const int64_t count = p.declare("count", int64_t{10000}, "messages to send");
  const int64_t size = p.declare("size", int64_t{0}, "payload bytes (frame_id length)");
  const double rate = p.declare("rate", 0.0, "messages per second (0: as fast as possible)");
  const bool asLog = p.declare("as_log", false, "publish modelcap.msgs.Log instead of Header");
  const bool latch = p.declare("latch", false, "latch the last message for late subscribers");
  const bool hold = p.declare("hold", false, "after sending, keep running until SIGINT");
  const int64_t stallMs = p.declare("stall_ms", int64_t{0},
                                    "while holding, each round of the loop is held this long by "
                                    "work (a node busy rendering, answering subscriptions late)");
  const int64_t reliableLingerMs =
      p.declare("reliable_linger_ms", int64_t{10000},
                "at exit, how long subscribers may take to read what was published");
  if (auto exit = args.finish()) return *exit;
  modelcap::NodeOptions options = args.nodeOptions();
  options.reliableLingerMs = static_cast<int>(reliableLingerMs);
  modelcap::Node node(options);
  std::string payload(static_cast<size_t>(size), 'x');
  auto start = std::chrono::steady_clock::now();
  auto pace = [&](int64_t i) {
    if (rate <= 0) return;
    auto due = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(static_cast<double>(i) / rate));
    while (node.ok() && std::chrono::steady_clock::now() < due) node.spinOnce(1);
  };
  if (asLog) {
    auto pub = node.advertise<modelcap::msgs::Log>(topic);
    if (!pub) return 1;
    for (int64_t i = 0; i < count && node.ok(); ++i) {
      modelcap::msgs::Log m;
      m.set_text(payload);
      if (!pub->publish(m).isOk()) return 3;
    }
  } else {
    auto pub = node.advertise<modelcap::msgs::Header>(
        topic, latch ? modelcap::QoS::latched(1) : modelcap::QoS::reliable());
    if (!pub) return 1;
    std::printf("advertised\n");
    std::fflush(stdout);
    for (int64_t i = 0; i < count && node.ok(); ++i) {
      pace(i);
      modelcap::msgs::Header h;
      h.set_seq(static_cast<uint64_t>(i + 1));
      h.set_frame_id(payload);
      auto st = pub->publish(h);
      if (!st.isOk()) {
        std::fprintf(stderr, "publish failed: %s\n", st.toString().c_str());
        return 3;
      }
    }
  }
  std::printf("sent %lld\n", static_cast<long long>(count));
  std::fflush(stdout);
  if (hold) {
    if (stallMs > 0) {
      node.createTimer(std::chrono::milliseconds(1), [&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(stallMs));
      });
    }
    node.spin();
  }
  return 0;
}
