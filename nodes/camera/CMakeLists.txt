# modelcap-camera: synchronised frame sets from the studio, capture folders, videos, devices.
modelcap_library(NAME modelcap_camera_node
  SOURCES src/camera_node.cpp
  DEPS modelcap_graph modelcap_studio modelcap_msgs opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs opencv_videoio)
modelcap_executable(NAME modelcap-camera SOURCES main.cpp DEPS modelcap_camera_node)
