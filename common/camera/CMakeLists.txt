modelcap_library(NAME modelcap_camera
  SOURCES src/camera.cpp src/calibration_io.cpp src/rigs.cpp src/png.cpp
  DEPS modelcap_core Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs ZLIB::ZLIB)
