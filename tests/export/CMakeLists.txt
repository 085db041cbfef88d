# The exporters against the clients people use (gltf-validator from npm, tovrmlx3d,
# assimp) and against common/body's forward kinematics.
modelcap_test(NAME test_export SOURCES test_export.cpp
  DEPS modelcap_export modelcap_avatar modelcap_avatar_capture modelcap_studio modelcap_features modelcap_segment
    nlohmann_json::nlohmann_json
  LABELS interop TIMEOUT 300 RESOURCE_LOCK npm)
modelcap_bench(NAME bench_export SOURCES bench_export.cpp
  DEPS modelcap_export modelcap_avatar modelcap_avatar_capture modelcap_studio modelcap_features modelcap_segment opencv_imgcodecs)
