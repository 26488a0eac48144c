// Example 1: identify the vibration mode from a free-decay accelerometer record.
// A 9.3 Hz mode with 2 % damping rings after a stop, sampled at 1 kHz with sensor noise;
// identify() finds its frequency and damping with their standard deviations.
// Build: part of the CMake project (target example_01_identify). Run without arguments.
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <vector>

#include "settle/identify.hpp"

int main() {
  const double f = 9.3, zeta = 0.02, rate = 1000.0;
  const double w = 2 * std::numbers::pi * f, wd = w * std::sqrt(1 - zeta * zeta);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<double> acc;
  for (int k = 0; k < 3000; ++k) {
    const double t = k / rate;
    acc.push_back(std::exp(-zeta * w * t) * std::cos(wd * t + 0.3) + noise(rng));
  }
  const settle::IdentifyResult r = settle::identify(acc, rate);
  if (!r.ok()) {
    std::printf("no mode: %s\n", r.message.c_str());
    return 1;
  }
  const settle::IdentifiedMode& m = *r.dominant();
  std::printf("f = %.4f +- %.4f Hz, zeta = %.5f +- %.5f (truth %.1f Hz, %.2f)\n", m.frequency_hz,
              m.frequency_std_hz, m.damping_ratio, m.damping_std, f, zeta);
  return std::abs(m.frequency_hz - f) < 5 * m.frequency_std_hz ? 0 : 1;
}
