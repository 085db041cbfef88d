modelcap_library(NAME modelcap_launch
  SOURCES src/launch_file.cpp src/supervisor.cpp
  DEPS modelcap_core yaml-cpp Threads::Threads)
