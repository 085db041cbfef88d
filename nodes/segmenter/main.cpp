// modelcap-segmenter: chroma-keys camera/<view>/image into silhouette/<view>.
#include <cstdio>
#include <exception>

#include "modelcap/graph/node_args.hpp"
#include "modelcap/segmenter/segmenter_node.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("segmenter",
                          "Chroma-keys camera/<view>/image into silhouette/<view> (mask, "
                          "8-connected border chain, quality flags).",
                          argc, argv);
  auto options = modelcap::declareSegmenterParams(args.params());
  if (auto exit = args.finish()) return *exit;
  if (!options) {
    std::fprintf(stderr, "modelcap-segmenter: %s\n", options.status().message().c_str());
    return 2;
  }
  if (auto s = options->validate(); !s.isOk()) {
    std::fprintf(stderr, "modelcap-segmenter: %s\n", s.message().c_str());
    return 2;
  }
  try {
    modelcap::Node node(args.nodeOptions());
    return modelcap::runSegmenterNode(node, *options);
  } catch (const std::exception& e) {  // start-up only: a bad node name, sockets
    std::fprintf(stderr, "modelcap-segmenter: %s\n", e.what());
    return 1;
  }
}
