modelcap_test(NAME test_camera SOURCES test_camera.cpp DEPS modelcap_camera)
