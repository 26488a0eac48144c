# The `settle` Python package: the pybind11 extension settle._settle (bind*.cpp, a thin client
# over the library, numpy arrays in and out) and python/settle/ (__init__.py, the type stubs).
# The build tree holds the package in build/python/settle, so PYTHONPATH=build/python imports
# it; `pip install .` (pyproject.toml, setup.py) installs it with the robot data.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(settle_python module.cpp bind_identify.cpp bind_trajectory.cpp
                                  bind_models.cpp bind_robot.cpp)
set(SETTLE_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/settle)
set_target_properties(settle_python PROPERTIES OUTPUT_NAME _settle
                                               LIBRARY_OUTPUT_DIRECTORY ${SETTLE_PYTHON_PACKAGE_DIR})
target_compile_definitions(settle_python PRIVATE SETTLE_PYTHON_MODULE)
target_link_libraries(settle_python PRIVATE settle::core settle::io settle::robot settle::twin)
settle_warnings(settle_python)
foreach(file __init__.py __init__.pyi _settle.pyi py.typed)
  configure_file(settle/${file} ${SETTLE_PYTHON_PACKAGE_DIR}/${file} COPYONLY)
endforeach()

if(SETTLE_BUILD_TESTS)
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES ENVIRONMENT
                      "PYTHONPATH=${PROJECT_BINARY_DIR}/python;SETTLE_CLI=$<TARGET_FILE:settle_cli>")
  # pip install . into a virtual environment (reusing this build), then the installed module.
  add_test(NAME python_pip_install
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tests/pip_install.sh ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR} ${Python3_EXECUTABLE})
  set_tests_properties(python_pip_install PROPERTIES LABELS package TIMEOUT 600)
endif()
