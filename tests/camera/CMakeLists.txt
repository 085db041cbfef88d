modelcap_test(NAME test_camera SOURCES test_camera.cpp DEPS modelcap_camera)
modelcap_test(NAME test_png SOURCES test_png.cpp DEPS modelcap_camera opencv_imgcodecs opencv_imgproc)
modelcap_bench(NAME bench_png SOURCES bench_png.cpp DEPS modelcap_camera opencv_imgcodecs opencv_imgproc)
