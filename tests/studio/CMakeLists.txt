modelcap_test(NAME test_studio SOURCES test_capture_folder.cpp test_studio.cpp
  DEPS modelcap_studio opencv_imgcodecs opencv_imgproc)
modelcap_bench(NAME bench_studio SOURCES bench_studio.cpp DEPS modelcap_studio opencv_imgproc)
