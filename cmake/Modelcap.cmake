# Project helpers: one way to declare a library, a node, a test and a benchmark.

set(MODELCAP_WARNINGS -Wall -Wextra -Wpedantic -Wno-missing-field-initializers
  -Wno-maybe-uninitialized)  # GCC 12 false positives in std::variant/optional
if(MODELCAP_WERROR)
  list(APPEND MODELCAP_WARNINGS -Werror)
endif()

# modelcap_library(NAME name SOURCES ... [DEPS ...] [PRIVATE_DEPS ...])
# Headers live in <dir>/include/modelcap/<area>/, sources in <dir>/src/.
function(modelcap_library)
  cmake_parse_arguments(A "" "NAME" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${A_NAME} STATIC ${A_SOURCES})
  target_include_directories(${A_NAME} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(${A_NAME} PUBLIC ${A_DEPS} PRIVATE ${A_PRIVATE_DEPS})
  target_compile_options(${A_NAME} PRIVATE ${MODELCAP_WARNINGS})
  set_target_properties(${A_NAME} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()

# modelcap_executable(NAME exe SOURCES ... [DEPS ...]) -> build/bin/<exe>
function(modelcap_executable)
  cmake_parse_arguments(A "" "NAME" "SOURCES;DEPS" ${ARGN})
  add_executable(${A_NAME} ${A_SOURCES})
  target_link_libraries(${A_NAME} PRIVATE ${A_DEPS})
  target_compile_options(${A_NAME} PRIVATE ${MODELCAP_WARNINGS})
endfunction()

# modelcap_test(NAME t SOURCES ... [DEPS ...] [LABELS ...] [TIMEOUT s] [RESOURCE_LOCK name])
# RESOURCE_LOCK serialises tests that share something outside the build (e.g. the npm
# folder the interop tests install into on first use).
# A GoogleTest binary; each TEST becomes one ctest entry. Tests run with the
# build's bin/ folder in MODELCAP_BIN_DIR so multi-process tests find executables.
function(modelcap_test)
  if(NOT MODELCAP_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(A "" "NAME;TIMEOUT;RESOURCE_LOCK" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 120)
  endif()
  add_executable(${A_NAME} ${A_SOURCES})
  target_link_libraries(${A_NAME} PRIVATE ${A_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_options(${A_NAME} PRIVATE ${MODELCAP_WARNINGS})
  set_target_properties(${A_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  target_compile_definitions(${A_NAME} PRIVATE
    MODELCAP_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    MODELCAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  set(props TIMEOUT ${A_TIMEOUT} ENVIRONMENT "MODELCAP_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
  if(A_LABELS)
    list(APPEND props LABELS "${A_LABELS}")
  endif()
  if(A_RESOURCE_LOCK)
    list(APPEND props RESOURCE_LOCK "${A_RESOURCE_LOCK}")
  endif()
  gtest_discover_tests(${A_NAME} DISCOVERY_MODE PRE_TEST PROPERTIES ${props})
endfunction()

# modelcap_bench(NAME b SOURCES ... [DEPS ...]) -> build/bench/<b>, run by `make bench`.
function(modelcap_bench)
  if(NOT MODELCAP_BUILD_BENCH)
    return()
  endif()
  cmake_parse_arguments(A "" "NAME" "SOURCES;DEPS" ${ARGN})
  add_executable(${A_NAME} ${A_SOURCES})
  target_link_libraries(${A_NAME} PRIVATE ${A_DEPS} modelcap_bench_support)
  target_compile_options(${A_NAME} PRIVATE ${MODELCAP_WARNINGS})
  set_target_properties(${A_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bench)
  target_compile_definitions(${A_NAME} PRIVATE
    MODELCAP_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
    MODELCAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  set_property(GLOBAL APPEND PROPERTY MODELCAP_BENCHES ${A_NAME})
endfunction()

# Adds every immediate sub-folder of the current source folder that has a CMakeLists.txt,
# in sorted order, so areas can be added without editing a shared list.
# -DMODELCAP_AREAS="core;graph" limits a build to those areas (a developer convenience).
function(modelcap_add_subdirectories)
  file(GLOB children LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
  list(SORT children)
  foreach(child ${children})
    if(MODELCAP_AREAS AND NOT child IN_LIST MODELCAP_AREAS)
      continue()
    endif()
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${child} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${child}/CMakeLists.txt)
      add_subdirectory(${child})
    endif()
  endforeach()
endfunction()

# add_bag_replay_test(NAME n LAUNCH file.yaml BAG in.mcap EXPECT golden.mcap
#                     RECORD /topic ... [PLAY /topic ...] [PLAY_CAMERAS view ...]
#                     [IGNORE_FIELDS f ...]
#                     [REPEAT n] [LOAD] [DEPENDS target ...] [ARGS name:=value ...])
# PLAY_CAMERAS v adds /camera/v/image and /camera/v/calibration to PLAY (a camera's topics
# without the bag's ground truth). Runs the launch file under lock-step play of BAG, records the RECORD topics and compares
# them with EXPECT message by message (`modelcap bag replay`). To regenerate a golden file
# on purpose: MODELCAP_REGENERATE_GOLDEN=1 ctest -R <name> (see docs/replay.md).
function(add_bag_replay_test)
  if(NOT MODELCAP_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(A "LOAD" "NAME;LAUNCH;BAG;EXPECT;REPEAT;TIMEOUT" "RECORD;PLAY;PLAY_CAMERAS;IGNORE_FIELDS;DEPENDS;ARGS" ${ARGN})
  foreach(v ${A_PLAY_CAMERAS})
    list(APPEND A_PLAY /camera/${v}/image /camera/${v}/calibration)
  endforeach()
  if(NOT A_REPEAT)
    set(A_REPEAT 1)
  endif()
  if(NOT A_TIMEOUT)
    set(A_TIMEOUT 300)
  endif()
  set(cmd $<TARGET_FILE:modelcap> bag replay ${A_LAUNCH} ${A_BAG} --expect ${A_EXPECT}
      --out ${CMAKE_BINARY_DIR}/replay/${A_NAME}.mcap --repeat ${A_REPEAT} --record ${A_RECORD})
  if(A_PLAY)
    list(APPEND cmd --play ${A_PLAY})
  endif()
  foreach(f ${A_IGNORE_FIELDS})
    list(APPEND cmd --ignore-field ${f})
  endforeach()
  foreach(a ${A_ARGS})
    list(APPEND cmd --arg ${a})
  endforeach()
  if(A_LOAD)
    list(APPEND cmd --load)
  endif()
  file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/replay)
  add_test(NAME ${A_NAME} COMMAND ${cmd})
  set_tests_properties(${A_NAME} PROPERTIES TIMEOUT ${A_TIMEOUT}
    ENVIRONMENT "MODELCAP_BIN_DIR=${CMAKE_BINARY_DIR}/bin" RUN_SERIAL TRUE)
endfunction()
