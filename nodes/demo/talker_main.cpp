// modelcap-talker: publishes a modelcap.msgs.Header on `chatter` at `rate_hz`.
#include "header.pb.h"
#include "modelcap/core/strings.hpp"
#include "modelcap/graph/node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("talker", "Publishes a greeting on 'chatter'.", argc, argv);
  const double rate = args.params().declare("rate_hz", 10.0, "messages per second");
  const std::string text = args.params().declare("text", "hello", "frame_id of each message");
  if (auto exit = args.finish()) return *exit;
  if (rate <= 0) {
    std::fprintf(stderr, "modelcap-talker: rate_hz must be > 0 (got %g)\n", rate);
    return 2;
  }
  modelcap::Node node(args.nodeOptions());
  auto pub = node.advertise<modelcap::msgs::Header>("chatter");
  if (!pub) {
    node.error(pub.status().message());
    return 1;
  }
  uint64_t seq = 0;
  node.createTimer(std::chrono::nanoseconds(static_cast<int64_t>(1e9 / rate)), [&] {
    modelcap::msgs::Header h;
    h.set_stamp_ns(node.now());
    h.set_frame_id(text);
    h.set_seq(++seq);
    if (auto s = pub->publish(h); !s.isOk()) node.warn(s.message());
  });
  node.info(modelcap::str("publishing on ", pub->topic(), " at ", rate, " Hz"));
  return node.spin();
}
