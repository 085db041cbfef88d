// modelcap-listener: logs what arrives on `chatter`, and any gap in the sequence.
#include "header.pb.h"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("listener", "Logs the messages on 'chatter'.", argc, argv);
  const int64_t every = args.params().declare("log_every", int64_t{10}, "log every N-th message");
  if (auto exit = args.finish()) return *exit;
  modelcap::Node node(args.nodeOptions());
  uint64_t count = 0;
  auto sub = node.subscribe<modelcap::msgs::Header>(
      "chatter", [&](const modelcap::msgs::Header& h, const modelcap::MessageInfo& info) {
        if (++count % static_cast<uint64_t>(std::max<int64_t>(1, every)) == 0) {
          node.info(modelcap::str("heard '", h.frame_id(), "' #", h.seq(), " (", count,
                                  " so far) from ", info.publisher ? info.publisher->node() : "?"));
        }
      });
  if (!sub) {
    node.error(sub.status().message());
    return 1;
  }
  int rc = node.spin();
  auto c = sub->counters();
  node.info(modelcap::str("received ", c.received, ", gaps ", c.gaps));
  return rc;
}
