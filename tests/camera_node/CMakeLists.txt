modelcap_test(NAME test_camera_node SOURCES test_camera_node.cpp
  DEPS modelcap_camera_node modelcap_studio opencv_imgcodecs opencv_videoio TIMEOUT 180)
if(MODELCAP_BUILD_TESTS)
  add_dependencies(test_camera_node modelcap modelcap-camera)
  target_include_directories(test_camera_node PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../graph)
endif()
modelcap_test(NAME test_sample_bags SOURCES test_sample_bags.cpp DEPS modelcap_bag modelcap_msgs)
