# settle-mock-robot: the mock controllers of settle::robot_io on loopback, optionally moving the
# digital twin (which is why it lives here and not in settle_robot_io, which has no MuJoCo).
add_executable(settle_mock_robot main.cpp twin_plant.cpp)
set_target_properties(settle_mock_robot PROPERTIES OUTPUT_NAME settle-mock-robot
                                                   RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(settle_mock_robot PRIVATE settle::robot_io settle::twin CLI11::CLI11)
settle_warnings(settle_mock_robot)
