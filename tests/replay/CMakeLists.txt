# Bag-replay tests: a launch file under lock-step play, outputs against a golden bag.
modelcap_executable(NAME modelcap-test-relay SOURCES relay_main.cpp DEPS modelcap_graph)
modelcap_executable(NAME modelcap-test-combiner SOURCES combiner_main.cpp DEPS modelcap_graph)
modelcap_executable(NAME modelcap-make-replay-input SOURCES make_input.cpp DEPS modelcap_bag modelcap_graph)

add_bag_replay_test(NAME ReplayChain.MatchesGolden
  LAUNCH ${CMAKE_CURRENT_SOURCE_DIR}/chain.yaml
  BAG ${CMAKE_CURRENT_SOURCE_DIR}/data/chain_input.mcap
  EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/chain_golden.mcap
  RECORD /mid /out)
add_bag_replay_test(NAME ReplayChain.TwentyRunsIdenticalUnderLoad
  LAUNCH ${CMAKE_CURRENT_SOURCE_DIR}/chain.yaml
  BAG ${CMAKE_CURRENT_SOURCE_DIR}/data/chain_input.mcap
  EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/chain_golden.mcap
  RECORD /mid /out REPEAT 20 LOAD TIMEOUT 900)
modelcap_bench(NAME bench_replay SOURCES bench_replay.cpp DEPS modelcap_bagtools modelcap_bag modelcap_graph)
modelcap_bench(NAME bench_pipeline SOURCES bench_pipeline.cpp DEPS modelcap_replay modelcap_bag)
if(MODELCAP_BUILD_BENCH AND TARGET modelcap-segmenter AND TARGET modelcap-feature-detector)
  add_dependencies(bench_pipeline modelcap-segmenter modelcap-feature-detector)
endif()
modelcap_test(NAME test_frame_set_replay SOURCES test_frame_set_replay.cpp DEPS modelcap_replay
  TIMEOUT 120)
if(MODELCAP_BUILD_TESTS AND TARGET modelcap-segmenter AND TARGET modelcap-feature-detector)
  add_dependencies(test_frame_set_replay modelcap-segmenter modelcap-feature-detector)
endif()
modelcap_test(NAME test_diff SOURCES test_diff.cpp DEPS modelcap_replay modelcap_bag modelcap_graph modelcap_msgs)
