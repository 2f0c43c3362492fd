find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
file(GLOB SMARTTAXI_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(smart-taxi ${SMARTTAXI_CLI_SOURCES})
target_link_libraries(smart-taxi PRIVATE smarttaxi::tool CLI11::CLI11 nlohmann_json::nlohmann_json smarttaxi_warnings)
set_target_properties(smart-taxi PROPERTIES UNITY_BUILD ${SMARTTAXI_UNITY_BUILD} UNITY_BUILD_BATCH_SIZE 9)
# `cmake --install`: PREFIX/bin/smart-taxi (the deep plugin beside it in PREFIX/lib/smarttaxi/,
# where the CLI looks for it: cmake/deep.cmake).
install(TARGETS smart-taxi RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The deep agents (cmake/deep.cmake) are a plugin the CLI loads on first use of `--algo dqn`
# (smarttaxi/deep_plugin.hpp): linked in, Debian's libtorch would make every start of the CLI load
# 287 shared libraries (0.4 s of CPU, 166 MB resident), whatever the command; docs/deep.md.
if(SMARTTAXI_HAVE_DEEP)
  add_dependencies(smart-taxi smarttaxi_deep_plugin)
endif()
