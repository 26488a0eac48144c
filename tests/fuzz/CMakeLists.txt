# libFuzzer targets (clang only; see docs/robustness.md). Each is also a CTest test that runs it
# for SETTLE_FUZZ_SECONDS (default 5) on a copy of its seed corpus, so the CI's sanitizer build
# (scripts/check_clang.sh) fuzzes every target briefly; scripts/fuzz.sh runs them for long.
# Coverage guidance reaches into the library only when it is built with -DSETTLE_SANITIZE=ON
# (which adds -fsanitize=fuzzer-no-link everywhere); otherwise only the target file is guided.
set(SETTLE_FUZZ_SECONDS 5 CACHE STRING "Seconds each fuzz target runs as a CTest test")

function(settle_fuzz_target name)
  add_executable(${name} ${name}.cpp)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${ARGN})
  settle_warnings(${name})
  add_test(NAME ${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.sh $<TARGET_FILE:${name}>
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${SETTLE_FUZZ_SECONDS})
  set_tests_properties(${name} PROPERTIES LABELS fuzz)
endfunction()

settle_fuzz_target(fuzz_trajectory_csv settle::io)
settle_fuzz_target(fuzz_identify settle::core settle::io)
settle_fuzz_target(fuzz_pose_model settle::robot)
settle_fuzz_target(fuzz_robot_description settle::robot)
settle_fuzz_target(fuzz_design settle::core)
settle_fuzz_target(fuzz_streaming settle::core)
settle_fuzz_target(fuzz_dobot settle::robot_io)
settle_fuzz_target(fuzz_ur settle::robot_io)
settle_fuzz_target(fuzz_feedback_log settle::robot_io)
