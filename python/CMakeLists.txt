# The Python package smarttaxi: the pybind11 module smarttaxi._core (linking the core library only)
# and the package's Python files, laid out in ${PROJECT_BINARY_DIR}/python/smarttaxi so that
# PYTHONPATH=build/python imports it.
#
# The interpreter: Debian's /usr/bin/python3 with python3-numpy (the python3 first on PATH may be
# another one without Debian's packages). SMARTTAXI_PYTHON overrides it.
set(SMARTTAXI_PYTHON "" CACHE FILEPATH "The Python interpreter to build the package for (must import numpy)")
set(_candidates ${SMARTTAXI_PYTHON} /usr/bin/python3)
find_program(_path_python python3)
list(APPEND _candidates ${_path_python})
set(SMARTTAXI_PYTHON_EXE "")
foreach(py IN LISTS _candidates)
  if(py AND EXISTS "${py}")
    execute_process(COMMAND "${py}" -c "import numpy, sys; print(sys.version_info[0])"
                    RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_QUIET)
    if(_rc EQUAL 0)
      set(SMARTTAXI_PYTHON_EXE "${py}")
      break()
    endif()
  endif()
endforeach()
if(NOT SMARTTAXI_PYTHON_EXE)
  message(FATAL_ERROR "No Python with NumPy found (tried: ${_candidates}); install python3-numpy or set "
                      "-DSMARTTAXI_BUILD_PYTHON=OFF")
endif()
set(SMARTTAXI_PYTHON_EXE "${SMARTTAXI_PYTHON_EXE}" PARENT_SCOPE)
message(STATUS "smarttaxi Python package: built for ${SMARTTAXI_PYTHON_EXE}")

set(Python_EXECUTABLE "${SMARTTAXI_PYTHON_EXE}")
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(smarttaxi_python MODULE src/module.cpp src/vector.cpp src/train.cpp src/weather.cpp)
set_target_properties(smarttaxi_python PROPERTIES OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python/smarttaxi)
target_link_libraries(smarttaxi_python PRIVATE smarttaxi::core smarttaxi_warnings)
# pybind11's headers are not -Wshadow / -Wconversion clean: they are system headers here.
target_compile_options(smarttaxi_python PRIVATE -Wno-shadow)

# The package's Python files, copied on every build (cheap) so edits show up in build/python.
file(GLOB SMARTTAXI_PY_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/smarttaxi/*.py ${CMAKE_CURRENT_SOURCE_DIR}/smarttaxi/*.pyi
  ${CMAKE_CURRENT_SOURCE_DIR}/smarttaxi/py.typed)
add_custom_target(smarttaxi_python_files ALL
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/python/smarttaxi
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${SMARTTAXI_PY_FILES} ${PROJECT_BINARY_DIR}/python/smarttaxi/
  COMMENT "smarttaxi: Python files into build/python/smarttaxi")
add_dependencies(smarttaxi_python smarttaxi_python_files)
# The deep agents' plugin beside the module, where its loader looks (smarttaxi/deep_plugin.hpp):
# copied on every build (a copy after the module's link only left a stale plugin there when the
# plugin alone was rebuilt).
if(SMARTTAXI_HAVE_DEEP)
  add_custom_target(smarttaxi_python_plugin ALL
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/python/smarttaxi
    COMMAND ${CMAKE_COMMAND} -E copy_if_different $<TARGET_FILE:smarttaxi_deep_plugin> ${PROJECT_BINARY_DIR}/python/smarttaxi/
    COMMENT "smarttaxi: the deep agents' plugin into build/python/smarttaxi")
  add_dependencies(smarttaxi_python_plugin smarttaxi_deep_plugin)
  add_dependencies(smarttaxi_python smarttaxi_python_plugin)
endif()

if(SMARTTAXI_BUILD_TESTS)
  # The pytest suite (python/tests), run by `make test` with the rest.
  add_test(NAME python.pytest
    COMMAND ${SMARTTAXI_PYTHON_EXE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  # test_install.py runs `cmake --build` on this build tree (the target smarttaxi_python) and
  # Layering.ConsumeInstalled `cmake --install` from it: never both at once.
  set_tests_properties(python.pytest PROPERTIES RESOURCE_LOCK smarttaxi_build_tree ENVIRONMENT
    "PYTHONPATH=${PROJECT_BINARY_DIR}/python;SMARTTAXI_TEST_DATA=${PROJECT_SOURCE_DIR}/tests/data;SMARTTAXI_CLI=$<TARGET_FILE:smart-taxi>;SMARTTAXI_SOURCE_DIR=${PROJECT_SOURCE_DIR};SMARTTAXI_BUILD_DIR=${PROJECT_BINARY_DIR}")
endif()
