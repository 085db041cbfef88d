modelcap_test(NAME test_bag SOURCES test_bag.cpp DEPS modelcap_bag)
modelcap_test(NAME test_bag_conformance SOURCES test_bag_conformance.cpp DEPS modelcap_bag modelcap_bagtools nlohmann_json::nlohmann_json)
modelcap_test(NAME test_bag_interop SOURCES test_bag_interop.cpp DEPS modelcap_bag LABELS interop TIMEOUT 300 RESOURCE_LOCK npm)
modelcap_test(NAME test_bag_mutation SOURCES test_bag_mutation.cpp DEPS modelcap_bag)

# The same mutation test with the library and test compiled under ASan + UBSan.
option(MODELCAP_BAG_ASAN "Build test_bag_asan (bag library + mutation test with sanitizers)" ON)
if(MODELCAP_BAG_ASAN AND MODELCAP_BUILD_TESTS)
  set(_bag_src ${CMAKE_CURRENT_SOURCE_DIR}/../../common/bag/src)
  set(_san -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  modelcap_test(NAME test_bag_asan
    SOURCES test_bag_mutation.cpp ${_bag_src}/buffer.cpp ${_bag_src}/crc32.cpp ${_bag_src}/records.cpp
            ${_bag_src}/io.cpp ${_bag_src}/compression.cpp ${_bag_src}/writer.cpp
            ${_bag_src}/reader.cpp ${_bag_src}/recover.cpp
    DEPS modelcap_core zstd::libzstd_shared PkgConfig::LZ4 TIMEOUT 300)
  target_include_directories(test_bag_asan PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../common/bag/include)
  target_compile_options(test_bag_asan PRIVATE ${_san})
  target_link_options(test_bag_asan PRIVATE ${_san})
  target_compile_definitions(test_bag_asan PRIVATE MODELCAP_MUTATIONS=12000)
endif()

# libFuzzer target (clang only). See fuzz_bag.cpp and the README (bags) for how to run it.
# The bag sources are compiled into the target itself, so that libFuzzer's coverage
# instrumentation (and the sanitizers) cover the reader, not just the harness.
option(MODELCAP_FUZZ "Build the libFuzzer target fuzz_bag (needs clang)" OFF)
if(MODELCAP_FUZZ)
  set(_bag_src ${CMAKE_CURRENT_SOURCE_DIR}/../../common/bag/src)
  add_executable(fuzz_bag fuzz_bag.cpp ${_bag_src}/buffer.cpp ${_bag_src}/crc32.cpp
                 ${_bag_src}/records.cpp ${_bag_src}/io.cpp ${_bag_src}/compression.cpp
                 ${_bag_src}/writer.cpp ${_bag_src}/reader.cpp ${_bag_src}/recover.cpp)
  target_include_directories(fuzz_bag PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../../common/bag/include)
  target_link_libraries(fuzz_bag PRIVATE modelcap_core zstd::libzstd_shared PkgConfig::LZ4)
  target_compile_options(fuzz_bag PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(fuzz_bag PRIVATE -fsanitize=fuzzer,address,undefined)
  set_target_properties(fuzz_bag PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
endif()
modelcap_bench(NAME bench_bag SOURCES bench_bag.cpp DEPS modelcap_bag)
