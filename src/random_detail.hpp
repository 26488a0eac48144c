#pragma once
// Random draws whose values the code fixes, so that a seed gives the same numbers with every
// standard library (the standard specifies std::mt19937_64's sequence but leaves the algorithm
// of std::uniform_real_distribution open).

#include <cmath>
#include <cstdint>

namespace settle::detail {

/// A uniform draw in [0, 1) from one 64-bit generator output: x·2⁻⁶⁴ rounded to the nearest
/// double, and the largest double below 1 where that rounds up to 1. It is exactly what
/// libstdc++'s std::uniform_real_distribution<double>(0, 1) gives with std::mt19937_64 (one
/// call, generate_canonical), so the numbers settle published with it stay the same
/// (tests/test_evaluation.cpp checks both).
inline double unit_interval(std::uint64_t x) {
  const double u = static_cast<double>(x) * 0x1p-64;
  return u < 1.0 ? u : std::nextafter(1.0, 0.0);
}

}  // namespace settle::detail
