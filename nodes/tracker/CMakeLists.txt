# modelcap-tracker: the logic in a library (tests link it, no sockets), a thin main.
if(TARGET modelcap_track)  # common/ comes before nodes/
  modelcap_library(NAME modelcap_tracker
    SOURCES src/tracker_node.cpp
    DEPS modelcap_track modelcap_export modelcap_segmenter modelcap_camera_node
         modelcap_graph modelcap_msgs)
  modelcap_executable(NAME modelcap-tracker SOURCES main.cpp DEPS modelcap_tracker)
endif()
