find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
file(GLOB SMARTTAXI_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(smart-taxi ${SMARTTAXI_CLI_SOURCES})
target_link_libraries(smart-taxi PRIVATE smarttaxi::tool CLI11::CLI11 nlohmann_json::nlohmann_json smarttaxi_warnings)
set_target_properties(smart-taxi PROPERTIES UNITY_BUILD ${SMARTTAXI_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 9)
# The deep agents (cmake/deep.cmake): main() registers them when the CLI links them. Off by
# default: Debian's libtorch makes every start of the CLI load 287 shared libraries (0.4 s of CPU,
# 166 MB resident, far beyond the address-space limit of RealUseTest's memory test), whatever
# the command; docs/deep.md. -DSMARTTAXI_CLI_DEEP=ON gives `train --algo dqn`.
option(SMARTTAXI_CLI_DEEP "Link the deep agents (libtorch) into the smart-taxi CLI" OFF)
if(SMARTTAXI_HAVE_DEEP AND SMARTTAXI_CLI_DEEP)
  target_link_libraries(smart-taxi PRIVATE smarttaxi::deep)
  target_compile_definitions(smart-taxi PRIVATE SMARTTAXI_HAVE_DEEP)
endif()
