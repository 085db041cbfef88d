# modelcap-exporter: the logic in a library (tests link it, no sockets), a thin main.
if(TARGET modelcap_export)  # common/ comes before nodes/
  modelcap_library(NAME modelcap_exporter
    SOURCES src/exporter_node.cpp
    DEPS modelcap_export modelcap_graph modelcap_msgs)
  modelcap_executable(NAME modelcap-exporter SOURCES main.cpp DEPS modelcap_exporter)
endif()
