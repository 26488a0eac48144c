find_package(GTest REQUIRED)
include(GoogleTest)

# Links the allocation counter of counting_allocator.hpp into a test binary: its operator new
# and delete replacements, and the linker's --wrap routing malloc, calloc, realloc,
# aligned_alloc and posix_memalign of the binary's own code through the counter.
# Under ThreadSanitizer (which brings its own operator new) nothing is counted: the
# allocation tests are not run there (scripts/check_tsan.sh).
function(settle_count_allocations target)
  target_sources(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/counting_allocator.cpp)
  if(SETTLE_SANITIZE_THREAD)
    target_compile_definitions(${target} PRIVATE SETTLE_COUNTING_OFF)
    return()
  endif()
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
  test_tune.cpp
)
target_link_libraries(settle_tests PRIVATE settle::core settle::io nlohmann_json::nlohmann_json
                                           GTest::gtest_main)
target_compile_definitions(settle_tests PRIVATE
  SETTLE_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
settle_warnings(settle_tests)
gtest_discover_tests(settle_tests DISCOVERY_TIMEOUT 60)

# The libraries' layers (docs/architecture.md): no library uses one above it, and core, io and
# robot_io do not use MuJoCo.
add_test(NAME layers COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.sh
  $<TARGET_FILE:settle_core> $<TARGET_FILE:settle_io> $<TARGET_FILE:settle_robot>
  $<TARGET_FILE:settle_twin> $<TARGET_FILE:settle_robot_io> ${SETTLE_MUJOCO_LIBRARY_FILE})

# The command-line contract, exercised through the real executable.
add_test(NAME cli_contract COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_contract.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_pose_model COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_pose_model.sh $<TARGET_FILE:settle_cli>)

# settle::robot and settle::twin (MuJoCo): their own binary, with the allocation counter for
# test_twin.cpp's real-time test.
add_executable(settle_twin_tests test_robot.cpp test_twin.cpp test_evaluation.cpp test_calibration.cpp test_model_io.cpp
                                 test_physics_model.cpp test_model_command.cpp)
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
# settle tune: its worst-case residuals against an independent evaluation, on the measured beams
# too when ../shared/data is there.
add_test(NAME cli_tune COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_tune.sh $<TARGET_FILE:settle_cli>
                               ${PROJECT_SOURCE_DIR}/../shared/data)
# The tune report rendered by headless Chromium; skipped (exit 77) where it is not installed.
add_test(NAME cli_report_render COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_report_render.sh
                                        $<TARGET_FILE:settle_cli>)
set_tests_properties(cli_report_render PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 180)

# settle::robot_io: wire formats, checks, and the drivers against the mock controllers on
# loopback (every fault of docs/robots.md). No twin: the mocks use FollowerPlant.
add_executable(settle_robot_io_tests test_robot_io.cpp test_robot_io_mock.cpp)
target_link_libraries(settle_robot_io_tests PRIVATE settle::robot_io GTest::gtest_main)
settle_warnings(settle_robot_io_tests)
gtest_discover_tests(settle_robot_io_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 60)

# The whole loop through the robot interface against the twin-backed mock controller, one test
# per vendor (about half a minute each: an eight-stop calibration program in real time).
add_test(NAME cli_robot_loop_dobot COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_robot_loop.sh
                                           $<TARGET_FILE:settle_cli> $<TARGET_FILE:settle_mock_robot> dobot)
add_test(NAME cli_robot_loop_ur COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_robot_loop.sh
                                        $<TARGET_FILE:settle_cli> $<TARGET_FILE:settle_mock_robot> ur-cb3)
# Exit codes and stops of settle run / settle record for every fault, against the mock.
add_test(NAME cli_robot COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_robot.sh
                                $<TARGET_FILE:settle_cli> $<TARGET_FILE:settle_mock_robot>)
set_tests_properties(cli_robot_loop_dobot cli_robot_loop_ur PROPERTIES TIMEOUT 240)
# The drivers' streaming calls allocate nothing (a counting operator new: its own binary).
add_executable(settle_robot_io_alloc_tests test_robot_io_alloc.cpp)
target_link_libraries(settle_robot_io_alloc_tests PRIVATE settle::robot_io GTest::gtest_main)
settle_warnings(settle_robot_io_alloc_tests)
gtest_discover_tests(settle_robot_io_alloc_tests DISCOVERY_TIMEOUT 60)

# Every subcommand fed the classic bad inputs: documented exit codes, one-line messages, no
# partial files, no hang (docs/robustness.md).
add_test(NAME cli_robustness COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_robustness.sh $<TARGET_FILE:settle_cli>)

# settle as another project's dependency (tests/package.sh, tests/consumer): installed and found
# with find_package(settle) (seconds: no rebuild), and through add_subdirectory (compiles
# settle::core and settle::robot again, shared: about a minute on 2 cores (56 s), both cores, hence
# PROCESSORS 2). Not in a sanitizer build (ASan or TSan), whose static libraries a plain consumer
# cannot link.
if(PROJECT_IS_TOP_LEVEL AND NOT SETTLE_SANITIZE AND NOT SETTLE_SANITIZE_THREAD)
  foreach(mode install subdirectory)
    add_test(NAME package_${mode}
             COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/package.sh ${mode} ${PROJECT_SOURCE_DIR}
                     ${PROJECT_BINARY_DIR} ${CMAKE_COMMAND} ${CMAKE_GENERATOR})
  endforeach()
  set_tests_properties(package_install package_subdirectory PROPERTIES LABELS package TIMEOUT 900)
  set_tests_properties(package_subdirectory PROPERTIES PROCESSORS 2)
endif()
