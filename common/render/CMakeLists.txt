modelcap_library(NAME modelcap_render
  SOURCES src/renderer.cpp src/realism.cpp src/mesh.cpp
  DEPS modelcap_camera Eigen3::Eigen opencv_core opencv_imgproc)
