# modelcap-tracker: the logic without sockets, and the bag-replay golden test of the whole
# pipeline to the person's motion (segmenter -> feature-detector -> avatar-builder -> tracker).
if(TARGET modelcap_tracker)
  modelcap_test(NAME test_tracker_node SOURCES test_tracker_node.cpp
    DEPS modelcap_tracker modelcap_avatar_capture modelcap_studio TIMEOUT 300)
endif()

# The pipeline to the person's motion under lock-step replay of the arm-raise sample bag
# (100 frame sets): camera images and calibrations in, every /pose recorded and compared with
# the golden bag, byte for byte, twice. Regenerate on purpose (docs/replay.md):
#   MODELCAP_REGENERATE_GOLDEN=1 ctest --test-dir build -R ReplayTrack
if(TARGET modelcap_tracker AND TARGET modelcap-avatar-builder AND TARGET modelcap-segmenter)
  add_bag_replay_test(NAME ReplayTrack.ArmRaiseMatchesGolden
    LAUNCH ${CMAKE_SOURCE_DIR}/launch/track_nodes.yaml
    BAG ${CMAKE_SOURCE_DIR}/bags/studio_arm_raise.mcap
    EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/track_arm_raise_golden.mcap
    PLAY_CAMERAS front left back right
    RECORD /pose
    REPEAT 2
    TIMEOUT 400)
endif()
