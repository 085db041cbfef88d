# modelcap_avatar: the avatar builder (paper sections 2.3-2.5): the generic model deformed to
# the person's silhouettes, its skeleton, the texture atlas, the silhouette refinement, and the
# Avatar message conversions.
modelcap_library(NAME modelcap_avatar
  SOURCES src/avatar.cpp src/part_map.cpp src/builder.cpp src/texture.cpp src/refine.cpp
    src/uv_atlas.cpp
  DEPS modelcap_core modelcap_body modelcap_camera modelcap_render modelcap_features
    modelcap_msgs Eigen3::Eigen opencv_core
  PRIVATE_DEPS modelcap_segment opencv_imgproc opencv_imgcodecs)
# modelcap_avatar_capture: a capture folder through the front end into the builder, in one
# process (`modelcap avatar build`), and the files it writes.
modelcap_library(NAME modelcap_avatar_capture
  SOURCES src/avatar_capture.cpp
  DEPS modelcap_avatar modelcap_features modelcap_segment modelcap_studio
  PRIVATE_DEPS opencv_imgproc)
