# `cmake --install`: the headers, both libraries and a CMake package, so that a project can
#   find_package(smarttaxi 0.1 REQUIRED)              # or COMPONENTS core / tool
#   target_link_libraries(app PRIVATE smarttaxi::core)  # or smarttaxi::tool
# (examples/consumer/ does, and tests/layering/ builds it against an installed copy).
include(CMakePackageConfigHelpers)
set(SMARTTAXI_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/smarttaxi)

install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/smarttaxi DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS smarttaxi_core EXPORT smarttaxiCoreTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS smarttaxi_tool EXPORT smarttaxiToolTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(EXPORT smarttaxiCoreTargets NAMESPACE smarttaxi:: DESTINATION ${SMARTTAXI_CMAKE_DIR})
install(EXPORT smarttaxiToolTargets NAMESPACE smarttaxi:: DESTINATION ${SMARTTAXI_CMAKE_DIR})

configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/smarttaxiConfig.cmake.in
  ${PROJECT_BINARY_DIR}/smarttaxiConfig.cmake INSTALL_DESTINATION ${SMARTTAXI_CMAKE_DIR})
# 0.x: a new minor version may change the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/smarttaxiConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/smarttaxiConfig.cmake ${PROJECT_BINARY_DIR}/smarttaxiConfigVersion.cmake
  DESTINATION ${SMARTTAXI_CMAKE_DIR})
