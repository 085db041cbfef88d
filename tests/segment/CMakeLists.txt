modelcap_test(NAME test_segment SOURCES test_segment.cpp
  DEPS modelcap_segment modelcap_render opencv_imgcodecs)
