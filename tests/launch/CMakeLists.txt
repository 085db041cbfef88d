if(NOT MODELCAP_BUILD_TESTS)
  return()
endif()
# A stand-in node the supervisor tests start (build/bin/launch_test_child).
modelcap_executable(NAME launch_test_child SOURCES launch_test_child.cpp)
modelcap_test(NAME test_launch
  SOURCES test_launch_file.cpp test_supervisor.cpp test_examples.cpp launch_test_util.cpp
  DEPS modelcap_launch modelcap_core)
add_dependencies(test_launch launch_test_child)

# Lists in a launch file's parameters reach the nodes as lists: the segment pipeline with
# `views: [front, left]` (and `roles: [...]`) under replay of the still sample records one
# silhouette and one features message per listed view, and none of '/silhouette/[front'.
if(TARGET modelcap-segmenter AND TARGET modelcap-feature-detector)
  add_test(NAME LaunchLists.ViewsAsAYamlListReachTheNodes
    COMMAND $<TARGET_FILE:modelcap> bag replay ${CMAKE_CURRENT_SOURCE_DIR}/data/segment_list_views.yaml
      ${CMAKE_SOURCE_DIR}/bags/studio_still.mcap
      --play /camera/front/image /camera/front/calibration /camera/left/image /camera/left/calibration
      --record /silhouette/front /silhouette/left /features/front /features/left
      --out ${CMAKE_BINARY_DIR}/replay/LaunchLists.mcap)
  set_tests_properties(LaunchLists.ViewsAsAYamlListReachTheNodes PROPERTIES TIMEOUT 120
    ENVIRONMENT "MODELCAP_BIN_DIR=${CMAKE_BINARY_DIR}/bin" RUN_SERIAL TRUE
    PASS_REGULAR_EXPRESSION "recorded 4,")
endif()
