modelcap_test(NAME test_body
  SOURCES test_skeleton.cpp test_kinematics.cpp
  DEPS modelcap_body)
