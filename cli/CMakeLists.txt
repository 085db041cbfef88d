# The `modelcap` command: one verb group per source file, registered in main.cpp.
modelcap_executable(NAME modelcap
  SOURCES main.cpp graph_commands.cpp launch_command.cpp bag_command.cpp replay_command.cpp
  DEPS modelcap_graph modelcap_launch modelcap_bagtools modelcap_replay CLI11::CLI11)
# modelcap studio render|sheet|bag
target_sources(modelcap PRIVATE studio_command.cpp)
target_link_libraries(modelcap PRIVATE modelcap_studio modelcap_camera_node modelcap_bag)
# modelcap eval segmentation|avatar, modelcap avatar build
target_sources(modelcap PRIVATE eval_command.cpp avatar_command.cpp)
target_link_libraries(modelcap PRIVATE modelcap_avatar_capture)
# modelcap export
target_sources(modelcap PRIVATE export_command.cpp)
target_link_libraries(modelcap PRIVATE modelcap_export)
# modelcap track, modelcap eval tracking
target_sources(modelcap PRIVATE track_command.cpp)
target_link_libraries(modelcap PRIVATE modelcap_track)
target_link_libraries(modelcap PRIVATE modelcap_evaluation)
# Every message type built in (all_messages.cpp), so `topic pub`/`echo` know all of
# modelcap.msgs even before a publisher registers one.
target_sources(modelcap PRIVATE all_messages.cpp)
