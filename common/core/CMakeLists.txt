modelcap_library(NAME modelcap_core
  SOURCES src/status.cpp src/strings.cpp src/files.cpp
  DEPS Threads::Threads)
