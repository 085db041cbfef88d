# The `modelcap` command: one verb group per source file, registered in main.cpp.
modelcap_executable(NAME modelcap
  SOURCES main.cpp graph_commands.cpp
  DEPS modelcap_graph CLI11::CLI11)
