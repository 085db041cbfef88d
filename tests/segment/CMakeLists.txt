modelcap_test(NAME test_segment SOURCES test_segment.cpp
  DEPS modelcap_segment modelcap_render modelcap_evaluation opencv_imgcodecs)
if(TARGET modelcap_segmenter)
  modelcap_test(NAME test_segmenter_node SOURCES test_segmenter_node.cpp
    DEPS modelcap_segmenter modelcap_render modelcap_evaluation opencv_imgcodecs)
  modelcap_test(NAME test_segmenter_graph SOURCES test_segmenter_graph.cpp
    DEPS modelcap_segmenter modelcap_render modelcap_evaluation)
endif()
modelcap_bench(NAME bench_segment SOURCES bench_segment.cpp
  DEPS modelcap_segment modelcap_render modelcap_evaluation opencv_imgproc)
if(TARGET modelcap_body)
  modelcap_test(NAME test_segment_human SOURCES test_segment_human.cpp
    DEPS modelcap_segment modelcap_render modelcap_body modelcap_evaluation opencv_imgcodecs)
endif()
if(TARGET modelcap_body AND TARGET modelcap_studio)
  modelcap_test(NAME test_segment_subjects SOURCES test_segment_subjects.cpp
    DEPS modelcap_segment modelcap_render modelcap_body modelcap_studio modelcap_evaluation
      opencv_imgcodecs TIMEOUT 300)
endif()
