find_package(benchmark REQUIRED)
add_executable(bench_design bench_design.cpp)
target_link_libraries(bench_design PRIVATE settle::core benchmark::benchmark)
settle_warnings(bench_design)
add_executable(pose_model_study pose_model_study.cpp)
target_link_libraries(pose_model_study PRIVATE settle::core)
settle_warnings(pose_model_study)
add_executable(bench_pose_model bench_pose_model.cpp)
target_link_libraries(bench_pose_model PRIVATE settle::core benchmark::benchmark)
settle_warnings(bench_pose_model)
add_executable(bench_twin bench_twin.cpp)
target_link_libraries(bench_twin PRIVATE settle::twin benchmark::benchmark)
settle_warnings(bench_twin)
add_executable(bench_streaming bench_streaming.cpp)
target_link_libraries(bench_streaming PRIVATE settle::core settle::io benchmark::benchmark)
settle_warnings(bench_streaming)
add_executable(bench_identify bench_identify.cpp)
target_link_libraries(bench_identify PRIVATE settle::core benchmark::benchmark)
settle_warnings(bench_identify)
# The Monte Carlo study of docs/identification.md: built, not run by ctest.
add_executable(study_identification study_identification.cpp)
target_link_libraries(study_identification PRIVATE settle::core)
settle_warnings(study_identification)
# The study of docs/identification.md on stops, close modes, clipped and quantised records and
# split records (measured ones with --data): built, not run by ctest.
add_executable(study_identification_defects study_identification_defects.cpp)
target_link_libraries(study_identification_defects PRIVATE settle::core settle::io)
settle_warnings(study_identification_defects)
# The physics-vs-quadratic study of docs/pose_model.md (## Physics model): built, not run by ctest.
add_executable(physics_model_study physics_model_study.cpp)
target_link_libraries(physics_model_study PRIVATE settle::twin)
settle_warnings(physics_model_study)
# The twin's step against a fine reference (docs/performance.md): built, not run by ctest.
add_executable(twin_step_study twin_step_study.cpp)
target_link_libraries(twin_step_study PRIVATE settle::twin)
settle_warnings(twin_step_study)
# The oracle study of docs/results.md (shapers from the twin's own modes): built, not run by ctest.
add_executable(oracle_study oracle_study.cpp)
target_link_libraries(oracle_study PRIVATE settle::twin)
settle_warnings(oracle_study)
# The sender-timing benchmark of docs/robots.md (60 s at 125 Hz and 500 Hz against the mocks):
# built, not run by ctest.
add_executable(bench_jitter bench_jitter.cpp)
target_link_libraries(bench_jitter PRIVATE settle::robot_io settle::robot)
settle_warnings(bench_jitter)
# The warm start of the exact EI family (src/design_ei_seed.inc): built, not run by ctest.
add_executable(ei_seed_fit ei_seed_fit.cpp)
target_link_libraries(ei_seed_fit PRIVATE settle::core)
settle_warnings(ei_seed_fit)
