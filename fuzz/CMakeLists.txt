# libFuzzer targets, one per parser or loader, built with clang and
# -fsanitize=fuzzer,address,undefined (the library too). Configure this folder on its own:
#   cmake -S fuzz -B build-fuzz -DCMAKE_CXX_COMPILER=clang++-14
# `make fuzz` does that and runs each target (fuzz/run.sh); see fuzz/README.md.
cmake_minimum_required(VERSION 3.25)
project(smarttaxi_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): -DCMAKE_CXX_COMPILER=clang++-14")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Everything, the library included, is instrumented for coverage and the sanitizers; a UBSan
# report aborts (a finding) instead of printing and going on.
string(APPEND CMAKE_CXX_FLAGS
  " -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer")
set(SMARTTAXI_BUILD_CLI OFF CACHE BOOL "" FORCE)
set(SMARTTAXI_BUILD_TESTS OFF CACHE BOOL "" FORCE)
set(SMARTTAXI_BUILD_BENCH OFF CACHE BOOL "" FORCE)
set(SMARTTAXI_WERROR ON CACHE BOOL "" FORCE)
# The deep agents (libtorch) are not fuzzed here: Debian's libtorch headers do not build with clang 14.
set(SMARTTAXI_DEEP OFF CACHE BOOL "" FORCE)
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/.. smarttaxi)

find_package(ZLIB REQUIRED)
find_package(nlohmann_json REQUIRED)
set(SMARTTAXI_FUZZ_TARGETS run_config fare_config qtable_csv qtable_binary checkpoint rollout store store_roundtrip map
  report_run stored_summary value_list replay_state)
foreach(t IN LISTS SMARTTAXI_FUZZ_TARGETS)
  add_executable(fuzz_${t} ${t}_fuzz.cpp)
  target_link_libraries(fuzz_${t} PRIVATE smarttaxi::tool ZLIB::ZLIB smarttaxi_warnings)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
target_compile_definitions(fuzz_checkpoint PRIVATE SMARTTAXI_FUZZ_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/configs")
# The run folder reader of `report` and the value lists of `sweep` live in apps/: compiled in.
target_sources(fuzz_report_run PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../apps/report_folder.cpp)
target_sources(fuzz_value_list PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../apps/value_list.cpp)
# The deep agents' replay memory is torch-free: compiled in (the deep library is off here).
target_sources(fuzz_replay_state PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../src/deep/replay.cpp)
foreach(t report_run value_list)
  target_include_directories(fuzz_${t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../apps)
endforeach()
foreach(t report_run stored_summary)
  target_link_libraries(fuzz_${t} PRIVATE nlohmann_json::nlohmann_json)
endforeach()
