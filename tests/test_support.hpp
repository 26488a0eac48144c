#pragma once
// Helpers shared by the test files: the seed of randomized property tests, poses in degrees,
// the limits of a six-joint arm.

#include <gtest/gtest.h>
#include <cstdint>
#include <cstdlib>
#include <exception>
#include <functional>
#include <initializer_list>
#include <numbers>
#include <string>
#include <vector>

#include "settle/trajectory.hpp"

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

/// Planning limits of a six-joint arm for the tests of the layers that know no robot
/// descriptions (core, io, robot_io): the CR16's speeds, 120 °/s for J1/J2 and 180 °/s for
/// J3–J6, full speed in 0.25 s, full acceleration in 0.05 s, positions ±360° (J3 ±160°); the
/// rule of motion_limits() for the cr16 description, written out.
inline JointLimits six_joint_limits() {
  constexpr double kDeg = std::numbers::pi / 180.0;
  JointLimits l;
  for (double v : {120.0, 120.0, 180.0, 180.0, 180.0, 180.0}) {
    l.velocity_rad_s.push_back(v * kDeg);
    l.acceleration_rad_s2.push_back(v / 0.25 * kDeg);
    l.jerk_rad_s3.push_back(v / 0.25 / 0.05 * kDeg);
  }
  for (double r : {360.0, 360.0, 160.0, 360.0, 360.0, 360.0}) {
    l.position_min_rad.push_back(-r * kDeg);
    l.position_max_rad.push_back(r * kDeg);
  }
  return l;
}

/// The message of the exception `f()` throws, or "no error".
inline std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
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
