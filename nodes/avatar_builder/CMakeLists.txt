# modelcap-avatar-builder: the logic in a library (tests link it, no sockets), a thin main.
# Links the node libraries whose message conversions it reads (silhouettes, features,
# calibrations).
if(TARGET modelcap_avatar)  # common/ comes before nodes/
  modelcap_library(NAME modelcap_avatar_builder
    SOURCES src/avatar_builder_node.cpp
    DEPS modelcap_avatar modelcap_feature_detector modelcap_segmenter modelcap_camera_node
      modelcap_graph modelcap_msgs)
  modelcap_executable(NAME modelcap-avatar-builder SOURCES main.cpp DEPS modelcap_avatar_builder)
endif()
