modelcap_test(NAME test_body
  SOURCES test_skeleton.cpp test_kinematics.cpp test_motion.cpp test_mesh.cpp
  DEPS modelcap_body)

modelcap_bench(NAME bench_body SOURCES bench_body.cpp DEPS modelcap_body)
