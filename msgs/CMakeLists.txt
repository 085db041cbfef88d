# Every .proto in this folder (package modelcap.msgs) compiles into one library.
# foxglove/: Foxglove's schemas (package foxglove), for recordings Foxglove's panels show.
file(GLOB MODELCAP_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/foxglove/*.proto)
list(SORT MODELCAP_PROTOS)
set(MODELCAP_MSGS_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen/modelcap/msgs)
file(MAKE_DIRECTORY ${MODELCAP_MSGS_OUT})
add_library(modelcap_msgs STATIC ${MODELCAP_PROTOS})
protobuf_generate(TARGET modelcap_msgs LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${MODELCAP_MSGS_OUT})
target_include_directories(modelcap_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR}/gen ${MODELCAP_MSGS_OUT})
target_link_libraries(modelcap_msgs PUBLIC protobuf::libprotobuf)
set_target_properties(modelcap_msgs PROPERTIES POSITION_INDEPENDENT_CODE ON)
