find_package(GTest REQUIRED)
include(GoogleTest)

# Links the allocation counter of counting_allocator.hpp into a test binary: its operator new
# and delete replacements, and the linker's --wrap routing malloc, calloc, realloc,
# aligned_alloc and posix_memalign of the binary's own code through the counter.
function(settle_count_allocations target)
  target_sources(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/counting_allocator.cpp)
  target_link_options(${target} PRIVATE
    "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=aligned_alloc,--wrap=posix_memalign")
endfunction()

# One binary for the core and io modules: test_<module>.cpp files, one per module.
add_executable(settle_tests
  test_mode_shaper.cpp
  test_design.cpp
  test_robustness.cpp
  test_io.cpp
  test_pose_model.cpp
  test_trajectory.cpp
  test_trajectory_io.cpp
  test_identify.cpp
)
target_link_libraries(settle_tests PRIVATE settle::core settle::io nlohmann_json::nlohmann_json
                                           GTest::gtest_main)
target_compile_definitions(settle_tests PRIVATE
  SETTLE_SHARED_DATA_DIR="${CMAKE_SOURCE_DIR}/../shared/data"
  SETTLE_CLI="$<TARGET_FILE:settle_cli>")
settle_warnings(settle_tests)
gtest_discover_tests(settle_tests DISCOVERY_TIMEOUT 60)

# The command-line contract, exercised through the real executable.
add_test(NAME cli_contract COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_contract.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_pose_model COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_pose_model.sh $<TARGET_FILE:settle_cli>)

# settle::robot and settle::twin (MuJoCo): their own binary, with the allocation counter for
# test_twin.cpp's real-time test.
add_executable(settle_twin_tests test_robot.cpp test_twin.cpp test_evaluation.cpp test_calibration.cpp
                                 test_physics_model.cpp)
target_link_libraries(settle_twin_tests PRIVATE settle::twin settle::mujoco nlohmann_json::nlohmann_json
                                                GTest::gtest_main)
settle_warnings(settle_twin_tests)
settle_count_allocations(settle_twin_tests)
gtest_discover_tests(settle_twin_tests DISCOVERY_TIMEOUT 60)
add_test(NAME cli_physics COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_physics.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_twin COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_twin.sh $<TARGET_FILE:settle_cli>)
# calibrate, evaluate and fit --model physics: bit-identical at 1, 2 and 7 threads.
add_test(NAME cli_determinism COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_determinism.sh $<TARGET_FILE:settle_cli>)

# The streaming filter's tests count allocations (counting_allocator.hpp), so they get a
# binary of their own.
add_executable(settle_streaming_tests test_streaming.cpp)
target_link_libraries(settle_streaming_tests PRIVATE settle::core GTest::gtest_main)
settle_warnings(settle_streaming_tests)
settle_count_allocations(settle_streaming_tests)
gtest_discover_tests(settle_streaming_tests DISCOVERY_TIMEOUT 60)

# settle trajectory and settle shape, through the real executable.
add_test(NAME cli_shape COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_shape.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_demo COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_demo.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_calibrate COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_calibrate.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_identify COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_identify.sh $<TARGET_FILE:settle_cli>)

# Every subcommand fed the classic bad inputs: documented exit codes, one-line messages, no
# partial files, no hang (docs/robustness.md).
add_test(NAME cli_robustness COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_robustness.sh $<TARGET_FILE:settle_cli>)
