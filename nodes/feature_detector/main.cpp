// modelcap-feature-detector: silhouette/<view> (+ camera/<view>/calibration) into
// features/<view>.
#include <cstdio>
#include <exception>

#include "modelcap/feature_detector/feature_detector_node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("feature_detector",
                          "Finds the body landmarks (head top, hands, feet, armpits, crotch) and "
                          "the seven body parts in silhouette/<view>, all views of a frame set "
                          "together, and publishes features/<view>.",
                          argc, argv);
  auto options = modelcap::declareFeatureDetectorParams(args.params());
  if (auto exit = args.finish()) return *exit;
  if (!options) {
    std::fprintf(stderr, "modelcap-feature-detector: %s\n", options.status().message().c_str());
    return 2;
  }
  if (auto s = options->validate(); !s.isOk()) {
    std::fprintf(stderr, "modelcap-feature-detector: %s\n", s.message().c_str());
    return 2;
  }
  try {
    modelcap::Node node(args.nodeOptions());
    return modelcap::runFeatureDetectorNode(node, *options);
  } catch (const std::exception& e) {  // start-up only: a bad node name, sockets
    std::fprintf(stderr, "modelcap-feature-detector: %s\n", e.what());
    return 1;
  }
}
