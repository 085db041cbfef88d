# modelcap-segmenter: the logic in a library (tests link it, no sockets), a thin main.
modelcap_library(NAME modelcap_segmenter
  SOURCES src/segmenter_node.cpp
  DEPS modelcap_segment modelcap_camera modelcap_graph modelcap_msgs opencv_imgcodecs)
modelcap_executable(NAME modelcap-segmenter SOURCES main.cpp DEPS modelcap_segmenter)
