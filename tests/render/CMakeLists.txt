modelcap_test(NAME test_render SOURCES test_render.cpp DEPS modelcap_render opencv_imgcodecs)
modelcap_bench(NAME bench_render SOURCES bench_render.cpp DEPS modelcap_render opencv_imgproc)
