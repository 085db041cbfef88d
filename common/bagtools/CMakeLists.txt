# modelcap_bagtools: the logic behind `modelcap bag ...` (record, info, cat, export, recover,
# play), usable from tests without the command line.
modelcap_library(NAME modelcap_bagtools
  SOURCES src/record.cpp src/inspect.cpp src/play.cpp src/foxglove.cpp
  DEPS modelcap_bag modelcap_graph opencv_core opencv_imgcodecs
  PRIVATE_DEPS modelcap_msgs Eigen3::Eigen)
