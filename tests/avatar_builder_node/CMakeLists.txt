# modelcap-avatar-builder: the logic without sockets, and the bag-replay golden test of the
# capture pipeline up to the avatar (segmenter -> feature-detector -> avatar-builder).
if(TARGET modelcap_avatar_builder)
  modelcap_test(NAME test_avatar_builder_node SOURCES test_avatar_builder_node.cpp
    DEPS modelcap_avatar_builder modelcap_feature_detector modelcap_studio TIMEOUT 300)
endif()

# The avatar pipeline under lock-step replay of the still sample bag: camera images and
# calibrations in, the latched /avatar recorded and compared with the golden bag, byte for
# byte. Regenerate on purpose (docs/replay.md):
#   MODELCAP_REGENERATE_GOLDEN=1 ctest --test-dir build -R ReplayAvatar
if(TARGET modelcap_avatar_builder AND TARGET modelcap-segmenter)
  add_bag_replay_test(NAME ReplayAvatar.StillMatchesGolden
    LAUNCH ${CMAKE_SOURCE_DIR}/launch/avatar_nodes.yaml
    BAG ${CMAKE_SOURCE_DIR}/bags/studio_still.mcap
    EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/data/avatar_still_golden.mcap
    PLAY_CAMERAS front left back right
    RECORD /avatar
    REPEAT 3
    TIMEOUT 240)
endif()
