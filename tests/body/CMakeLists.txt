modelcap_test(NAME test_body
  SOURCES test_skeleton.cpp
  DEPS modelcap_body)
