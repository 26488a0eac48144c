#pragma once
// Helpers shared by the test files: the seed of randomized property tests, poses in degrees.

#include <gtest/gtest.h>
#include <cstdint>
#include <cstdlib>
#include <initializer_list>
#include <numbers>
#include <string>
#include <vector>

namespace settle::test {

/// Seed of the randomized property tests: fixed (20261213) unless SETTLE_TEST_SEED overrides
/// it, and printed so a failure can be replayed.
inline std::uint64_t seed() {
  std::uint64_t s = 20261213;
  if (const char* env = std::getenv("SETTLE_TEST_SEED")) s = std::strtoull(env, nullptr, 10);
  ::testing::Test::RecordProperty("seed", std::to_string(s));
  return s;
}

/// Angles given in degrees, in radians.
inline std::vector<double> deg(std::initializer_list<double> values) {
  std::vector<double> out;
  for (double v : values) out.push_back(v * std::numbers::pi / 180.0);
  return out;
}

/// Expects `f()` to throw an `E` whose message contains `text`.
template <class E, class F>
void expect_throws_with(F&& f, const std::string& text) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one whose message contains '" << text << "'";
  } catch (const E& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
  }
}

}  // namespace settle::test
