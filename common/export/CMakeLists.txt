# modelcap_export: the avatar and its motion as glTF 2.0 (.glb), VRML97 H-Anim 1.1, BVH and
# OBJ (docs/export.md).
modelcap_library(NAME modelcap_export
  SOURCES src/export.cpp src/gltf.cpp src/vrml.cpp src/html.cpp
  DEPS modelcap_avatar modelcap_bag modelcap_body modelcap_core
  PRIVATE_DEPS nlohmann_json::nlohmann_json opencv_imgcodecs)
