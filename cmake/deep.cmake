# smarttaxi::deep: the DQN agents on libtorch (Debian's libtorch-dev, CPU), on top of the core.
# Only this target, and the programs that link it (the CLI, its tests and bench), see torch: the
# core and the tool neither include nor link it (tests/layering/ checks the core's archive).
#   -DSMARTTAXI_DEEP=OFF   leave it out even where Torch is installed
# The sanitizer presets leave it out (CMakePresets.json): Debian's libtorch is not built with
# ASan/TSan, so its threads and allocations would be reported or missed (docs/deep.md).
option(SMARTTAXI_DEEP "Build the deep agents (smarttaxi::deep) if libtorch is found" ON)
set(SMARTTAXI_HAVE_DEEP OFF)
if(SMARTTAXI_DEEP)
  find_package(Torch QUIET CONFIG)
  if(Torch_FOUND)
    set(SMARTTAXI_HAVE_DEEP ON)
  else()
    message(STATUS "smarttaxi: libtorch not found, building without the deep agents (apt-get install libtorch-dev)")
  endif()
endif()
if(SMARTTAXI_HAVE_DEEP)
  file(GLOB SMARTTAXI_DEEP_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/deep/*.cpp)
  add_library(smarttaxi_deep ${SMARTTAXI_DEEP_SOURCES})
  add_library(smarttaxi::deep ALIAS smarttaxi_deep)
  # TorchConfig puts its flags in TORCH_CXX_FLAGS (the old-ABI define Debian's build does not
  # need) and its libraries in TORCH_LIBRARIES; the headers stay PRIVATE to this target.
  target_link_libraries(smarttaxi_deep PUBLIC smarttaxi_core PRIVATE ${TORCH_LIBRARIES} $<BUILD_INTERFACE:smarttaxi_warnings>)
  # -fno-math-errno: std::sqrt without errno, so Adam's loop over the parameters vectorises (the
  # same values: sqrt is exact either way).
  target_compile_options(smarttaxi_deep PRIVATE $<$<CONFIG:Release>:-O3> -fno-math-errno)
  set_target_properties(smarttaxi_deep PROPERTIES EXPORT_NAME deep POSITION_INDEPENDENT_CODE ON)
  # The plugin the CLI loads on first use of a deep algorithm (smarttaxi/deep_plugin.hpp):
  # build/lib/smarttaxi/smarttaxi-deep.so, the deep library and its own copy of the core with
  # every symbol but the entry point hidden (--exclude-libs), bound to its own definitions.
  add_library(smarttaxi_deep_plugin MODULE ${PROJECT_SOURCE_DIR}/src/deep/plugin/plugin.cpp)
  target_link_libraries(smarttaxi_deep_plugin PRIVATE smarttaxi_deep smarttaxi_core ${TORCH_LIBRARIES}
    $<BUILD_INTERFACE:smarttaxi_warnings>)
  target_link_options(smarttaxi_deep_plugin PRIVATE -Wl,--exclude-libs,ALL -Wl,-Bsymbolic -Wl,--no-undefined)
  set_target_properties(smarttaxi_deep_plugin PROPERTIES OUTPUT_NAME smarttaxi-deep PREFIX ""
    LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib/smarttaxi)
  # Installed where the CLI looks for it (src/agents/deep_plugin.cpp: EXE_DIR/../lib/smarttaxi),
  # so not under CMAKE_INSTALL_LIBDIR (lib/x86_64-linux-gnu for the prefix /usr).
  install(TARGETS smarttaxi_deep_plugin LIBRARY DESTINATION lib/smarttaxi)
  message(STATUS "smarttaxi: deep agents on libtorch ${Torch_VERSION}")
endif()
