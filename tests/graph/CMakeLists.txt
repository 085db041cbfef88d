modelcap_executable(NAME modelcap-test-talker SOURCES test_talker.cpp DEPS modelcap_graph)
modelcap_executable(NAME modelcap-test-listener SOURCES test_listener.cpp DEPS modelcap_graph)

modelcap_test(NAME test_graph_unit SOURCES test_graph_unit.cpp DEPS modelcap_graph)
modelcap_test(NAME test_graph_inproc SOURCES test_graph_inproc.cpp DEPS modelcap_graph)
modelcap_test(NAME test_graph_multiprocess SOURCES test_graph_multiprocess.cpp
  DEPS modelcap_graph TIMEOUT 180)
if(MODELCAP_BUILD_TESTS)
  add_dependencies(test_graph_multiprocess modelcap modelcap-test-talker modelcap-test-listener)
endif()

modelcap_bench(NAME bench_graph SOURCES bench_graph.cpp DEPS modelcap_graph)
modelcap_test(NAME test_lockstep SOURCES test_lockstep.cpp DEPS modelcap_graph)
modelcap_test(NAME test_frame_sync SOURCES test_frame_sync.cpp DEPS modelcap_graph)
# Two network namespaces joined by a veth pair (root only; skips without the privileges).
modelcap_test(NAME test_graph_netns SOURCES test_graph_netns.cpp DEPS modelcap_graph TIMEOUT 180)
if(MODELCAP_BUILD_TESTS)
  add_dependencies(test_graph_netns modelcap modelcap-test-talker modelcap-test-listener)
endif()
