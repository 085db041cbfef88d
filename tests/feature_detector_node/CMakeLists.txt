# modelcap-feature-detector: the logic without sockets, the node over real sockets, and the
# bag-replay golden test of the segment pipeline (segmenter -> feature-detector).
if(TARGET modelcap_feature_detector)
  modelcap_test(NAME test_feature_detector_node SOURCES test_feature_detector_node.cpp
    DEPS modelcap_feature_detector modelcap_studio)
  modelcap_test(NAME test_feature_detector_graph SOURCES test_feature_detector_graph.cpp
    DEPS modelcap_feature_detector modelcap_studio)
endif()
if(TARGET modelcap_launch AND TARGET modelcap-feature-detector AND TARGET modelcap-camera)
  modelcap_test(NAME test_segment_launch SOURCES test_segment_launch.cpp DEPS modelcap_launch)
endif()

# The segment pipeline under lock-step replay of the still sample bag: camera images and
# calibrations in, silhouettes and features recorded and compared with the golden bag.
# Regenerate on purpose (docs/replay.md):
#   MODELCAP_REGENERATE_GOLDEN=1 ctest --test-dir build -R ReplaySegment
if(TARGET modelcap_feature_detector AND TARGET modelcap-segmenter)
  set(segment_views front left back right)
  set(segment_record)
  foreach(v ${segment_views})
    list(APPEND segment_record /silhouette/${v} /features/${v})
  endforeach()
  add_bag_replay_test(NAME ReplaySegment.StillMatchesGolden
    LAUNCH ${CMAKE_SOURCE_DIR}/launch/segment_nodes.yaml
    BAG ${CMAKE_SOURCE_DIR}/bags/studio_still.mcap
    EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/segment_still_golden.mcap
    PLAY_CAMERAS ${segment_views}
    RECORD ${segment_record}
    TIMEOUT 120)
  # Determinism: five runs in a row, every one byte-identical to the golden bag (~10 s).
  add_bag_replay_test(NAME ReplaySegment.StillFiveRunsIdentical
    LAUNCH ${CMAKE_SOURCE_DIR}/launch/segment_nodes.yaml
    BAG ${CMAKE_SOURCE_DIR}/bags/studio_still.mcap
    EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/segment_still_golden.mcap
    PLAY_CAMERAS ${segment_views}
    RECORD ${segment_record}
    REPEAT 5
    TIMEOUT 180)
endif()
