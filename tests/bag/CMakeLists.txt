modelcap_test(NAME test_bag SOURCES test_bag.cpp DEPS modelcap_bag)
