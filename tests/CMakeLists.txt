# Shared support for benchmarks: a reporter that prints ratio tables.
if(MODELCAP_BUILD_BENCH)
  add_library(modelcap_bench_support STATIC bench/bench_support.cpp)
  target_include_directories(modelcap_bench_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
  target_link_libraries(modelcap_bench_support PUBLIC benchmark::benchmark)
endif()
modelcap_add_subdirectories()
