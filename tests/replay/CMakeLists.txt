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
modelcap_test(NAME test_diff SOURCES test_diff.cpp DEPS modelcap_replay modelcap_bag modelcap_graph modelcap_msgs)
