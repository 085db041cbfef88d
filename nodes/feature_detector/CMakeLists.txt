# modelcap-feature-detector: the logic in a library (tests link it, no sockets), a thin main.
# Links the segmenter node library (Silhouette decoding) and the camera node library
# (CameraCalibration -> Camera).
if(TARGET modelcap_features)  # common/ comes before nodes/
  modelcap_library(NAME modelcap_feature_detector
    SOURCES src/feature_detector_node.cpp
    DEPS modelcap_features modelcap_segmenter modelcap_camera_node modelcap_graph modelcap_msgs
    PRIVATE_DEPS opencv_imgcodecs opencv_imgproc)
  modelcap_executable(NAME modelcap-feature-detector SOURCES main.cpp
    DEPS modelcap_feature_detector)
  # Overlay PNGs of the pipeline's output from bags (make demo).
  modelcap_executable(NAME modelcap-feature-overlay SOURCES overlay_main.cpp
    DEPS modelcap_feature_detector modelcap_bag CLI11::CLI11 opencv_imgcodecs opencv_imgproc)
endif()
