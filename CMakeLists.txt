cmake_minimum_required(VERSION 3.22)
project(modelcap VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(MODELCAP_WERROR "Treat warnings as errors" OFF)
option(MODELCAP_BUILD_TESTS "Build the test suite" ON)
option(MODELCAP_BUILD_BENCH "Build the benchmarks" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(ModelcapDeps)
include(Modelcap)

enable_testing()

add_subdirectory(msgs)
add_subdirectory(common)
add_subdirectory(nodes)
add_subdirectory(cli)
if(MODELCAP_BUILD_TESTS OR MODELCAP_BUILD_BENCH)
  add_subdirectory(tests)
endif()
