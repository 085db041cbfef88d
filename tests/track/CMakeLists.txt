# The tracker library (paper section 3) against the studio's truth, and its benchmark.
modelcap_test(NAME test_track SOURCES test_track.cpp
  DEPS modelcap_track modelcap_avatar_capture modelcap_evaluation modelcap_studio
  TIMEOUT 300)
modelcap_bench(NAME bench_track SOURCES bench_track.cpp
  DEPS modelcap_track modelcap_avatar_capture modelcap_studio)
