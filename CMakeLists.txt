cmake_minimum_required(VERSION 3.25)
project(smarttaxi VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(SMARTTAXI_TOP_LEVEL ON)
else()
  set(SMARTTAXI_TOP_LEVEL OFF)
endif()
option(SMARTTAXI_BUILD_TESTS "Build the tests" ${SMARTTAXI_TOP_LEVEL})
option(SMARTTAXI_BUILD_BENCH "Build the benchmarks" ${SMARTTAXI_TOP_LEVEL})
option(SMARTTAXI_BUILD_CLI "Build the smart-taxi command-line tool" ON)
option(SMARTTAXI_BUILD_PYTHON "Build the Python package smarttaxi (pybind11, NumPy; python/)" ${SMARTTAXI_TOP_LEVEL})
option(SMARTTAXI_WERROR "Treat warnings as errors" OFF)
option(SMARTTAXI_UNITY_BUILD "Compile the libraries and the CLI as a few unity files (about half the build time; the tests are compiled file by file)" ON)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(nlohmann_json REQUIRED)

# Warnings for the project's own targets only.
add_library(smarttaxi_warnings INTERFACE)
target_compile_options(smarttaxi_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion $<$<BOOL:${SMARTTAXI_WERROR}>:-Werror>
  # GCC 12 reports false -Wrestrict positives inside std::string's operator+ (GCC bug 105651).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-restrict>)

# SMARTTAXI_LIBRARY_FLAGS: extra compile flags for the two libraries only. The sanitizer presets
# build everything at -O0 (the tool and the tests compile twice as fast) and the libraries, where
# the tests spend their time, at -O1 through this (CMakePresets.json).
set(SMARTTAXI_LIBRARY_FLAGS "" CACHE STRING "Extra compile flags for the library targets only")
separate_arguments(SMARTTAXI_LIBRARY_FLAGS_LIST UNIX_COMMAND "${SMARTTAXI_LIBRARY_FLAGS}")

# Two libraries. The core (every source under src/ but src/tool/): rng, maps and models, envs,
# agents, planning, exact evaluation, fare, weather, the binary files, the training session;
# position-independent (a Python extension links it), and it links fmt and Threads only: no
# SQLite, zlib, JSON, TOML or plotting (tests/layering/ checks). The tool (src/tool/): configs
# read from TOML, run folders, batches, the store, plots, progress; the CLI links it.
# Unity build: on 2 cores, parsing fmt, nlohmann/json, SQLite and (in the CLI) CLI11 once per few
# files instead of once per file halves the build (library 50 s -> 28 s, CLI 126 s -> 58 s).
file(GLOB_RECURSE SMARTTAXI_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.cpp)
list(FILTER SMARTTAXI_CORE_SOURCES EXCLUDE REGEX "^${PROJECT_SOURCE_DIR}/src/(tool|deep)/")
file(GLOB_RECURSE SMARTTAXI_TOOL_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/tool/*.cpp)

add_library(smarttaxi_core ${SMARTTAXI_CORE_SOURCES})
add_library(smarttaxi::core ALIAS smarttaxi_core)
target_link_libraries(smarttaxi_core PUBLIC fmt::fmt Threads::Threads PRIVATE $<BUILD_INTERFACE:smarttaxi_warnings>)
set_target_properties(smarttaxi_core PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME core)
# PIC without its cost: a global function may still be inlined within the library (-fPIC alone
# lets GCC assume another shared object can replace it).
target_compile_options(smarttaxi_core PRIVATE -fno-semantic-interposition)
# What a plugin compares with the program that loads it (registry_abi(); the deep agents' plugin).
target_compile_definitions(smarttaxi_core PRIVATE
  SMARTTAXI_BUILD_ABI="smarttaxi ${PROJECT_VERSION}, ${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}, $<CONFIG>")

add_library(smarttaxi_tool ${SMARTTAXI_TOOL_SOURCES})
add_library(smarttaxi::tool ALIAS smarttaxi_tool)
target_link_libraries(smarttaxi_tool PUBLIC smarttaxi_core
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json $<BUILD_INTERFACE:smarttaxi_warnings>)
set_target_properties(smarttaxi_tool PROPERTIES EXPORT_NAME tool)

foreach(lib smarttaxi_core smarttaxi_tool)
  set_target_properties(${lib} PROPERTIES UNITY_BUILD ${SMARTTAXI_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 8)
  target_include_directories(${lib} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_compile_options(${lib} PRIVATE $<$<CONFIG:Release>:-O3> ${SMARTTAXI_LIBRARY_FLAGS_LIST})
endforeach()

include(${PROJECT_SOURCE_DIR}/cmake/install.cmake)
# The deep agents (src/deep/, smarttaxi::deep) when libtorch is found (cmake/deep.cmake).
include(${PROJECT_SOURCE_DIR}/cmake/deep.cmake)

if(SMARTTAXI_BUILD_CLI)
  add_subdirectory(apps)
endif()
if(SMARTTAXI_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SMARTTAXI_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SMARTTAXI_BUILD_PYTHON)
  add_subdirectory(python)
endif()
