modelcap_test(NAME test_avatar SOURCES test_avatar.cpp
  DEPS modelcap_avatar modelcap_avatar_capture modelcap_evaluation modelcap_studio
    modelcap_features modelcap_segment opencv_imgproc opencv_imgcodecs
  TIMEOUT 300)
modelcap_bench(NAME bench_avatar SOURCES bench_avatar.cpp
  DEPS modelcap_avatar modelcap_avatar_capture modelcap_features modelcap_studio)
