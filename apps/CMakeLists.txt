find_package(CLI11 REQUIRED)
file(GLOB SMARTTAXI_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(smart-taxi ${SMARTTAXI_CLI_SOURCES})
target_link_libraries(smart-taxi PRIVATE smarttaxi::smarttaxi CLI11::CLI11 smarttaxi_warnings)
