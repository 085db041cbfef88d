# modelcap-exporter: the logic without sockets, and the bag-replay golden test of the capture
# pipeline to files (segmenter -> feature-detector -> avatar-builder -> exporter): the files'
# names, sizes and hashes (ExportReport on /export/written) byte-identical run after run.
if(TARGET modelcap_exporter)
  modelcap_test(NAME test_exporter_node SOURCES test_exporter_node.cpp
    DEPS modelcap_exporter modelcap_avatar modelcap_avatar_capture modelcap_studio modelcap_features modelcap_segment TIMEOUT 300)
endif()
if(TARGET modelcap_exporter AND TARGET modelcap_avatar_builder AND TARGET modelcap-segmenter)
  add_bag_replay_test(NAME ReplayExport.StillMatchesGolden
    LAUNCH ${CMAKE_SOURCE_DIR}/launch/export_nodes.yaml
    BAG ${CMAKE_SOURCE_DIR}/bags/studio_still.mcap
    EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/export_still_golden.mcap
    PLAY_CAMERAS front left back right
    RECORD /export/written
    ARGS out_dir:=${CMAKE_BINARY_DIR}/replay/export_files
    REPEAT 2
    TIMEOUT 240)
endif()
