modelcap_test(NAME test_features SOURCES test_features.cpp
  DEPS modelcap_features modelcap_evaluation modelcap_studio modelcap_segment opencv_imgcodecs
  TIMEOUT 300)
modelcap_bench(NAME bench_features SOURCES bench_features.cpp
  DEPS modelcap_features modelcap_studio modelcap_segment)
