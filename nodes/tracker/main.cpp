// modelcap-tracker: the latched avatar and silhouette/<view> into pose, one per frame set.
#include <cstdio>
#include <exception>

#include "modelcap/graph/node_args.hpp"
#include "modelcap/tracker/tracker_node.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args(
      "tracker",
      "Tracks the person (the latched avatar) through every frame set of "
      "silhouette/<view> by least-squares inverse kinematics on the twist chain "
      "and publishes pose (modelcap.msgs.BodyPose).",
      argc, argv);
  auto options = modelcap::declareTrackerParams(args.params());
  if (auto exit = args.finish()) return *exit;
  if (!options) {
    std::fprintf(stderr, "modelcap-tracker: %s\n", options.status().message().c_str());
    return 2;
  }
  if (auto s = options->validate(); !s.isOk()) {
    std::fprintf(stderr, "modelcap-tracker: %s\n", s.message().c_str());
    return 2;
  }
  try {
    modelcap::Node node(args.nodeOptions());
    return modelcap::runTrackerNode(node, *options);
  } catch (const std::exception& e) {  // start-up only: a bad node name, sockets
    std::fprintf(stderr, "modelcap-tracker: %s\n", e.what());
    return 1;
  }
}
