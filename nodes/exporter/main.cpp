// modelcap-exporter: the latched avatar (and a pose stream) into .glb, .wrl, .bvh and .obj files.
#include <cstdio>
#include <exception>

#include "modelcap/exporter/exporter_node.hpp"
#include "modelcap/graph/node_args.hpp"

int main(int argc, char** argv) {
  modelcap::NodeArgs args(
      "exporter",
      "Writes the avatar (avatar, latched) and the tracked motion (pose) as glTF "
      "2.0, VRML97 H-Anim, BVH and OBJ files into out_dir, and reports them on "
      "export/written.",
      argc, argv);
  auto options = modelcap::declareExporterParams(args.params());
  if (auto exit = args.finish()) return *exit;
  if (!options) {
    std::fprintf(stderr, "modelcap-exporter: %s\n", options.status().message().c_str());
    return 2;
  }
  if (auto s = options->validate(); !s.isOk()) {
    std::fprintf(stderr, "modelcap-exporter: %s\n", s.message().c_str());
    return 2;
  }
  try {
    modelcap::Node node(args.nodeOptions());
    return modelcap::runExporterNode(node, *options);
  } catch (const std::exception& e) {  // start-up only: a bad node name, sockets
    std::fprintf(stderr, "modelcap-exporter: %s\n", e.what());
    return 1;
  }
}
