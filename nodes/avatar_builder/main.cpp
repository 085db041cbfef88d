// modelcap-avatar-builder: silhouette/<view>, features/<view> and camera/<view>/image (+ the
// calibrations) into the latched avatar.
#include <cstdio>
#include <exception>

#include "modelcap/avatar_builder/avatar_builder_node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args("avatar_builder",
                          "Deforms the generic H-Anim model to the person seen in the views "
                          "(silhouette/<view>, features/<view>, camera/<view>/image), textures it "
                          "and publishes the latched avatar (modelcap.msgs.Avatar).",
                          argc, argv);
  auto options = modelcap::declareAvatarBuilderParams(args.params());
  if (auto exit = args.finish()) return *exit;
  if (!options) {
    std::fprintf(stderr, "modelcap-avatar-builder: %s\n", options.status().message().c_str());
    return 2;
  }
  if (auto s = options->validate(); !s.isOk()) {
    std::fprintf(stderr, "modelcap-avatar-builder: %s\n", s.message().c_str());
    return 2;
  }
  try {
    modelcap::Node node(args.nodeOptions());
    return modelcap::runAvatarBuilderNode(node, *options);
  } catch (const std::exception& e) {  // start-up only: a bad node name, sockets
    std::fprintf(stderr, "modelcap-avatar-builder: %s\n", e.what());
    return 1;
  }
}
