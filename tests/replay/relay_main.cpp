// Test node for replay tests: republishes each Header from `in` on `out`, with its frame_id
// tagged and its stamp shifted, the way a processing node turns one message into another.
#include "header.pb.h"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("relay", "Replay test: in -> out.", argc, argv);
  const std::string tag = args.params().declare("tag", "relayed", "appended to frame_id");
  if (auto exit = args.finish()) return *exit;
  modelcap::Node node(args.nodeOptions());
  auto pub = node.advertise<modelcap::msgs::Header>("out");
  if (!pub) return 1;
  auto sub = node.subscribe<modelcap::msgs::Header>(
      "in", [&](const modelcap::msgs::Header& h, const modelcap::MessageInfo&) {
        modelcap::msgs::Header out = h;
        out.set_frame_id(modelcap::str(h.frame_id(), "/", tag, "@", node.now()));
        (void)pub->publish(out);
      });
  if (!sub) return 1;
  return node.spin();
}
