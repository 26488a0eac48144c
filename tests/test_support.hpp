#pragma once
// Helpers shared by the test files: the seed of randomized property tests.

#include <gtest/gtest.h>
#include <cstdint>
#include <cstdlib>
#include <string>

namespace settle::test {

/// Seed of the randomized property tests: fixed (20261213) unless SETTLE_TEST_SEED overrides
/// it, and printed so a failure can be replayed.
inline std::uint64_t seed() {
  std::uint64_t s = 20261213;
  if (const char* env = std::getenv("SETTLE_TEST_SEED")) s = std::strtoull(env, nullptr, 10);
  ::testing::Test::RecordProperty("seed", std::to_string(s));
  return s;
}

}  // namespace settle::test
