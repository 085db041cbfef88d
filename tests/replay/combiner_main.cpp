// Test node for replay tests: pairs the Headers of `a` and `b` by stamp and publishes one
// combined Header on `out` per complete pair — a node that joins two topics.
#include <map>

#include "header.pb.h"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("combiner", "Replay test: a + b -> out.", argc, argv);
  if (auto exit = args.finish()) return *exit;
  modelcap::Node node(args.nodeOptions());
  auto pub = node.advertise<modelcap::msgs::Header>("out");
  if (!pub) return 1;
  std::map<int64_t, std::pair<std::string, std::string>> pending;  // stamp -> (a, b)
  uint64_t produced = 0;
  auto take = [&](const modelcap::msgs::Header& h, bool isA) {
    auto& p = pending[h.stamp_ns()];
    (isA ? p.first : p.second) = h.frame_id();
    if (p.first.empty() || p.second.empty()) return;
    modelcap::msgs::Header out;
    out.set_stamp_ns(h.stamp_ns());
    out.set_seq(++produced);
    out.set_frame_id(modelcap::str(p.first, "+", p.second));
    pending.erase(h.stamp_ns());
    (void)pub->publish(out);
  };
  auto a = node.subscribe<modelcap::msgs::Header>(
      "a", [&](const modelcap::msgs::Header& h, const modelcap::MessageInfo&) { take(h, true); });
  auto b = node.subscribe<modelcap::msgs::Header>(
      "b", [&](const modelcap::msgs::Header& h, const modelcap::MessageInfo&) { take(h, false); });
  if (!a || !b) return 1;
  return node.spin();
}
