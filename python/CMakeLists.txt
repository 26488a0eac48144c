# The `settle` Python module: a thin pybind11 client over the library.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
pybind11_add_module(settle_python module.cpp)
set_target_properties(settle_python PROPERTIES OUTPUT_NAME settle
                                               LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
target_compile_definitions(settle_python PRIVATE SETTLE_PYTHON_MODULE)
target_link_libraries(settle_python PRIVATE settle::core settle::io)
settle_warnings(settle_python)

if(SETTLE_BUILD_TESTS)
  add_test(NAME python_tests
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
endif()
