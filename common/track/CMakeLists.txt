# modelcap_track: the tracker (paper section 3): silhouette correspondences on a grid across
# each bone, least-squares inverse kinematics by SVD over the twist chain, any number of
# views; and the capture-folder run behind `modelcap track`.
modelcap_library(NAME modelcap_track
  SOURCES src/tracker.cpp src/track_capture.cpp
  DEPS modelcap_avatar modelcap_msgs modelcap_body modelcap_render modelcap_segment modelcap_camera Eigen3::Eigen opencv_core
  PRIVATE_DEPS modelcap_studio modelcap_export)
