find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE SMARTTAXI_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(FILTER SMARTTAXI_TEST_SOURCES EXCLUDE REGEX "/tests/deep/")  # their own binary, below
add_executable(smarttaxi_tests ${SMARTTAXI_TEST_SOURCES})
# A few test files a unity file (about half the tests' compile time, in each of CI's three builds).
set_target_properties(smarttaxi_tests PROPERTIES UNITY_BUILD ${SMARTTAXI_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 8)
# Files whose file-local helpers share a name with another file's (TempDir, lines_of, train_args, kRuns,
# plain): compiled on their own.
set_source_files_properties(cli/full_disk_test.cpp cli/kill_resume_test.cpp cli/results_test.cpp cli/tool_test.cpp
  cli/sweep_kill_test.cpp cli/worlds_cli_test.cpp weather/weather_test.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
target_link_libraries(smarttaxi_tests PRIVATE smarttaxi::tool GTest::gtest GTest::gtest_main smarttaxi_warnings)
target_compile_definitions(smarttaxi_tests PRIVATE
  SMARTTAXI_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  SMARTTAXI_CLI="$<TARGET_FILE:smart-taxi>")
add_dependencies(smarttaxi_tests smart-taxi)
# Test support headers (tests/support/) and SHA-256 of the copied conformance data (libcrypto).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_include_directories(smarttaxi_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smarttaxi_tests PRIVATE OpenSSL::Crypto)
# zlib: the core's CRC-32 is checked against zlib's crc32 (the core itself does not link zlib).
find_package(ZLIB REQUIRED)
target_link_libraries(smarttaxi_tests PRIVATE ZLIB::ZLIB)
# Plots and pictures read back (tests/support/image.hpp): libpng and giflib, as the deps list them.
find_package(PNG REQUIRED)
find_package(GIF REQUIRED)
target_link_libraries(smarttaxi_tests PRIVATE PNG::PNG GIF::GIF)
gtest_discover_tests(smarttaxi_tests DISCOVERY_TIMEOUT 60)

# The deep agents' tests (tests/deep/): a binary of their own that links libtorch, so the main
# test binary does not.
if(SMARTTAXI_HAVE_DEEP)
  file(GLOB SMARTTAXI_DEEP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/deep/*_test.cpp)
  add_executable(smarttaxi_deep_tests ${SMARTTAXI_DEEP_TEST_SOURCES})
  target_link_libraries(smarttaxi_deep_tests PRIVATE smarttaxi::deep smarttaxi::tool GTest::gtest GTest::gtest_main
    smarttaxi_warnings)
  # qnet_test.cpp checks the deep library's private network header (src/deep/qnet.hpp) against
  # libtorch's autograd and optimizer: it sees src/deep and torch.
  target_include_directories(smarttaxi_deep_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src/deep)
  target_link_libraries(smarttaxi_deep_tests PRIVATE ${TORCH_LIBRARIES})
  target_compile_definitions(smarttaxi_deep_tests PRIVATE SMARTTAXI_CLI="$<TARGET_FILE:smart-taxi>"
    SMARTTAXI_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
  add_dependencies(smarttaxi_deep_tests smart-taxi smarttaxi_deep_plugin)
  gtest_discover_tests(smarttaxi_deep_tests DISCOVERY_TIMEOUT 60)
endif()

# Layering (tests/layering/): no include cycles among the headers or the modules of src/; the
# core includes nothing of the tool; the core archive holds no SQLite, zlib, JSON, TOML or
# gnuplot and links into a shared library (PIC) with fmt and threads alone; an installed copy is
# found by examples/consumer, which links the core only, builds and trains.
set(SMARTTAXI_LAYERING ${CMAKE_CURRENT_SOURCE_DIR}/layering)
set(SMARTTAXI_PYTHON /usr/bin/python3)
add_test(NAME Layering.NoIncludeCycles
  COMMAND ${SMARTTAXI_PYTHON} ${SMARTTAXI_LAYERING}/check_includes.py ${PROJECT_SOURCE_DIR} cycles)
add_test(NAME Layering.CoreIncludesNoTool
  COMMAND ${SMARTTAXI_PYTHON} ${SMARTTAXI_LAYERING}/check_includes.py ${PROJECT_SOURCE_DIR} core)
add_test(NAME Layering.CoreArchiveSymbols
  COMMAND ${SMARTTAXI_PYTHON} ${SMARTTAXI_LAYERING}/check_core_archive.py symbols $<TARGET_FILE:smarttaxi_core> ${CMAKE_NM})
string(TOUPPER "${CMAKE_BUILD_TYPE}" SMARTTAXI_BUILD_TYPE_UPPER)
add_test(NAME Layering.CoreIsPic
  COMMAND ${SMARTTAXI_PYTHON} ${SMARTTAXI_LAYERING}/check_core_archive.py pic $<TARGET_FILE:smarttaxi_core>
    ${CMAKE_CXX_COMPILER} ${CMAKE_CURRENT_BINARY_DIR}/layering $<TARGET_LINKER_FILE:fmt::fmt>
    "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${SMARTTAXI_BUILD_TYPE_UPPER}} ${CMAKE_SHARED_LINKER_FLAGS}")
# Not under the sanitizers: the installed core would need their runtime in the consumer's link.
if(NOT CMAKE_BUILD_TYPE STREQUAL "Sanitize")
  add_test(NAME Layering.ConsumeInstalled
    COMMAND ${SMARTTAXI_PYTHON} ${SMARTTAXI_LAYERING}/consume_installed.py ${CMAKE_COMMAND} ${PROJECT_BINARY_DIR}
      ${PROJECT_SOURCE_DIR}/examples/consumer ${CMAKE_CURRENT_BINARY_DIR}/layering/consume ${CMAKE_CXX_COMPILER})
  set_tests_properties(Layering.ConsumeInstalled PROPERTIES TIMEOUT 900 RESOURCE_LOCK smarttaxi_build_tree)
endif()
