# modelcap_evaluation: measures against the studio's ground truth (mask IoU, boundary error,
# landmark error, part labels, avatar surface, joint and colour errors) and the capture-folder
# evaluations behind `modelcap eval`.
modelcap_library(NAME modelcap_evaluation
  SOURCES src/metrics.cpp src/segmentation_eval.cpp src/avatar_eval.cpp src/tracking_eval.cpp
  DEPS modelcap_core modelcap_features modelcap_segment modelcap_studio modelcap_avatar modelcap_export modelcap_msgs opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
