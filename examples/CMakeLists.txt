# Numbered examples, one per step of the data flow, each in C++ and in Python side by side and
# each run as a smoke test: identify, model, design, shape, stream, simulate.
set(settle_examples 01_identify 02_model 03_design_shaper 04_shape 05_stream 06_simulate)
foreach(example ${settle_examples})
  add_executable(example_${example} ${example}.cpp)
  target_link_libraries(example_${example} PRIVATE settle::core settle::robot settle::twin)
  settle_warnings(example_${example})
  if(SETTLE_BUILD_TESTS)
    add_test(NAME example_${example} COMMAND example_${example})
    if(SETTLE_BUILD_PYTHON AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${example}.py)
      add_test(NAME example_${example}_py COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/${example}.py)
      set_tests_properties(example_${example}_py PROPERTIES ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
    endif()
  endif()
endforeach()
# The README's quick start: it needs a model file, which tests/example_quickstart.sh fits with
# the CLI before running it.
add_executable(example_00_quickstart 00_quickstart.cpp)
target_link_libraries(example_00_quickstart PRIVATE settle::core settle::robot)
settle_warnings(example_00_quickstart)
if(SETTLE_BUILD_TESTS AND SETTLE_BUILD_CLI)
  add_test(NAME example_00_quickstart
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/example_quickstart.sh $<TARGET_FILE:settle_cli>
                   $<TARGET_FILE:example_00_quickstart>)
endif()
