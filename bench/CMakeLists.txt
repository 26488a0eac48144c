find_package(benchmark REQUIRED)
add_executable(bench_design bench_design.cpp)
target_link_libraries(bench_design PRIVATE settle::core benchmark::benchmark)
settle_warnings(bench_design)
