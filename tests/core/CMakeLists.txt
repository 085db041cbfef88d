modelcap_test(NAME test_core SOURCES test_status.cpp DEPS modelcap_core)
