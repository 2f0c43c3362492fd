find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE SMARTTAXI_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(smarttaxi_tests ${SMARTTAXI_TEST_SOURCES})
target_link_libraries(smarttaxi_tests PRIVATE smarttaxi::smarttaxi GTest::gtest GTest::gtest_main smarttaxi_warnings)
target_compile_definitions(smarttaxi_tests PRIVATE
  SMARTTAXI_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  SMARTTAXI_CLI="$<TARGET_FILE:smart-taxi>")
add_dependencies(smarttaxi_tests smart-taxi)
# Test support headers (tests/support/) and SHA-256 of the copied conformance data (libcrypto).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_include_directories(smarttaxi_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smarttaxi_tests PRIVATE OpenSSL::Crypto)
gtest_discover_tests(smarttaxi_tests DISCOVERY_TIMEOUT 60)
# Plots and pictures read back (tests/support/image.hpp): libpng and giflib, as the deps list them.
find_package(PNG REQUIRED)
find_package(GIF REQUIRED)
target_link_libraries(smarttaxi_tests PRIVATE PNG::PNG GIF::GIF)
