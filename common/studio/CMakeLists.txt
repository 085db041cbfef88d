# modelcap_studio: capture folders (read/write) and the synthetic studio (subject + motion +
# rig + renderer -> frames and ground truth), contact sheets.
modelcap_library(NAME modelcap_studio
  SOURCES src/capture_folder.cpp src/studio_subject.cpp src/studio.cpp src/studio_capture.cpp
    src/body_subject.cpp
  DEPS modelcap_core modelcap_camera modelcap_render modelcap_body Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json)
