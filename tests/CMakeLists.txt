find_package(GTest REQUIRED)
include(GoogleTest)

# One binary for the core and io modules: test_<module>.cpp files, one per module.
add_executable(settle_tests
  test_mode_shaper.cpp
  test_design.cpp
  test_robustness.cpp
  test_io.cpp
  test_identify.cpp
)
target_link_libraries(settle_tests PRIVATE settle::core settle::io GTest::gtest_main)
target_compile_definitions(settle_tests PRIVATE
  SETTLE_SHARED_DATA_DIR="${CMAKE_SOURCE_DIR}/../shared/data"
  SETTLE_CLI="$<TARGET_FILE:settle_cli>")
settle_warnings(settle_tests)
gtest_discover_tests(settle_tests DISCOVERY_TIMEOUT 60)

# The command-line contract, exercised through the real executable.
add_test(NAME cli_contract COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_contract.sh $<TARGET_FILE:settle_cli>)
add_test(NAME cli_identify COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_identify.sh $<TARGET_FILE:settle_cli>)
