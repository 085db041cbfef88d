# modelcap_features: extremities, key points, part limits and the seven body parts from
# silhouettes (paper section 2.3).
modelcap_library(NAME modelcap_features
  SOURCES src/features.cpp src/front_end.cpp
  DEPS modelcap_core modelcap_camera modelcap_segment opencv_core opencv_imgproc)
