add_executable(settle_cli
  main.cpp
  cli.cpp
  cmd_design.cpp
  cmd_identify.cpp
)
set_target_properties(settle_cli PROPERTIES OUTPUT_NAME settle RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
target_link_libraries(settle_cli PRIVATE settle::core settle::io CLI11::CLI11)
settle_warnings(settle_cli)
