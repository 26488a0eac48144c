// The twin's step against a fine reference (docs/performance.md, "Digital twin", Accuracy):
// a fast 0.6 s move of the CR16 at several payloads, its noiseless 4 kHz accelerometer trace at
// 0.25, 0.5 and 1 ms steps (the default scheme) against plain RK4 at 0.0625 ms. Run
// `build/bench/twin_step_study`; prints the largest and rms difference per payload and step.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <vector>

#include "settle/twin.hpp"

int main() {
  using namespace settle;
  constexpr double kDeg = std::numbers::pi / 180.0;
  const std::vector<double> a{0, 0, 90 * kDeg, 0, 90 * kDeg, 0};
  const std::vector<double> b{30 * kDeg, -20 * kDeg, 70 * kDeg, 20 * kDeg, 60 * kDeg, 30 * kDeg};
  JointCommand cmd;
  cmd.position_rad.assign(a.size(), {});
  constexpr int kSamples = 600;  // 0.6 s at 1 kHz, quintic blend
  for (int i = 0; i <= kSamples; ++i) {
    const double s = static_cast<double>(i) / kSamples, w = s * s * s * (10 - 15 * s + 6 * s * s);
    cmd.time_s.push_back(i / 1000.0);
    for (std::size_t j = 0; j < a.size(); ++j)
      cmd.position_rad[j].push_back(a[j] + w * (b[j] - a[j]));
  }
  const TwinConfig base = [] {
    TwinConfig c;
    c.command_rate_hz = 1000;
    c.accelerometer.sample_rate_hz = 4000;
    c.accelerometer.noise_density_mps2_per_sqrt_hz = 0;
    c.accelerometer.resolution_mps2 = 0;
    return c;
  }();
  std::printf("default sensor noise per sample at 26.667 kHz: %.3f m/s^2\n",
              TwinConfig{}.accelerometer.noise_std_mps2());
  for (double payload : {16.0, 4.0, 0.5}) {
    const Robot robot = load_robot("cr16", payload);
    auto trace = [&](bool every_stage, double step_s) {
      TwinConfig c = base;
      c.max_step_s = step_s;
      c.rigid_terms_every_stage = every_stage;
      return simulate(robot, c, cmd, 0.6).acc_mps2;
    };
    const auto truth = trace(true, 0.0625e-3);
    for (double h : {0.25e-3, 0.5e-3, 1e-3}) {
      const auto x = trace(false, h);
      double diff = 0, peak = 0, sum = 0;
      std::size_t n = 0;
      for (std::size_t ax = 0; ax < 3; ++ax) {
        for (std::size_t i = 0; i < x[ax].size(); ++i) {
          const double d = x[ax][i] - truth[ax][i];
          diff = std::max(diff, std::abs(d));
          peak = std::max(peak, std::abs(truth[ax][i] - truth[ax][0]));
          sum += d * d;
          ++n;
        }
      }
      std::printf(
          "payload %4.1f kg, step %.3g ms: max %.3g m/s^2 (%.3g of the peak %.3g), rms %.3g\n",
          payload, h * 1e3, diff, diff / peak, peak, std::sqrt(sum / static_cast<double>(n)));
    }
  }
}
