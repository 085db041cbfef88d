// modelcap-camera: see modelcap/camera_node/camera_node.hpp.
#include "modelcap/camera_node/camera_node.hpp"

int main(int argc, char** argv) {
  return modelcap::runCameraNodeMain(argc, argv);
}
