add_executable(settle_cli
  main.cpp
  cli.cpp
  cmd_design.cpp
  cmd_modes.cpp
  cmd_simulate.cpp
  svg_plot.cpp
  cmd_fit.cpp
  cmd_predict.cpp
  cmd_shape.cpp
  cmd_trajectory.cpp
  trajectory_output.cpp
  cmd_evaluate.cpp cmd_demo.cpp
  cmd_calibrate.cpp journal.cpp
  cmd_identify.cpp identify_options.cpp
  cmd_run.cpp
  cmd_tune.cpp
)
set_target_properties(settle_cli PROPERTIES OUTPUT_NAME settle RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(settle_cli PRIVATE settle::core settle::io settle::twin settle::robot_io nlohmann_json::nlohmann_json CLI11::CLI11)
settle_warnings(settle_cli)
