modelcap_library(NAME modelcap_replay
  SOURCES src/diff.cpp src/replay.cpp
  DEPS modelcap_bagtools modelcap_bag modelcap_graph modelcap_launch)
