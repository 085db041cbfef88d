modelcap_library(NAME modelcap_graph
  SOURCES
    src/type_support.cpp
    src/bytes_fields.cpp
    src/params.cpp
    src/names.cpp
    src/registry.cpp
    src/master.cpp
    src/master_client.cpp
    src/node.cpp
    src/node_args.cpp
    src/dynamic.cpp
    src/lockstep.cpp
  DEPS modelcap_core modelcap_msgs cppzmq CLI11::CLI11 Threads::Threads)
