# Two tiny nodes that show a live graph (make demo) and serve as a template for new nodes.
modelcap_executable(NAME modelcap-talker SOURCES talker_main.cpp DEPS modelcap_graph)
modelcap_executable(NAME modelcap-listener SOURCES listener_main.cpp DEPS modelcap_graph)
