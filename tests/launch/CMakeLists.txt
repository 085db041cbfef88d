if(NOT MODELCAP_BUILD_TESTS)
  return()
endif()
# A stand-in node the supervisor tests start (build/bin/launch_test_child).
modelcap_executable(NAME launch_test_child SOURCES launch_test_child.cpp)
modelcap_test(NAME test_launch
  SOURCES test_launch_file.cpp test_supervisor.cpp test_examples.cpp launch_test_util.cpp
  DEPS modelcap_launch modelcap_core)
add_dependencies(test_launch launch_test_child)
