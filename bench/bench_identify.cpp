// Identification time: run `build/bench/bench_identify`. Results in docs/performance.md.
// The target: 1 s of the paper's 26.667 kHz accelerometer data identified in ≤ 2 ms.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "settle/identify.hpp"

namespace {

// 1 s at 26.667 kHz: gravity offset 0.98 g, modes as given, white noise for 30 dB SNR of the
// first mode, quantised to 0.488 mg/LSB (the paper's sensor, Table 2).
std::vector<double> record(const std::vector<std::array<double, 3>>& modes, double rate_hz) {
  std::mt19937_64 rng(20261213);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double sigma = modes.front()[2] / std::sqrt(2.0 * 1000.0);
  std::vector<double> x(static_cast<std::size_t>(rate_hz));
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / rate_hz;
    double v = 0.98 + sigma * gauss(rng);
    for (const auto& [f, z, a] : modes) {
      const double wn = 2.0 * std::numbers::pi * f;
      v += a * std::exp(-z * wn * t) * std::cos(wn * std::sqrt(1.0 - z * z) * t + 0.3);
    }
    x[i] = std::round(v / 0.488e-3) * 0.488e-3;
  }
  return x;
}

const std::vector<double>& one_mode() {
  static const std::vector<double> x = record({{8.0, 0.015, 0.2}}, 26667.0);
  return x;
}

const std::vector<double>& two_modes() {
  static const std::vector<double> x = record({{8.0, 0.015, 0.2}, {21.0, 0.03, 0.1}}, 26667.0);
  return x;
}

void run(benchmark::State& state, const std::vector<double>& x, settle::IdentifyMethod method,
         double rate_hz = 26667.0) {
  settle::IdentifyOptions options;
  options.method = method;
  for (auto _ : state) {
    const settle::IdentifyResult r = settle::identify(x, rate_hz, options);
    if (!r.ok()) state.SkipWithError("no mode identified");
    benchmark::DoNotOptimize(r.modes.data());
  }
}

void BM_auto_26k667_1s_one_mode(benchmark::State& s) {
  run(s, one_mode(), settle::IdentifyMethod::automatic);
}
void BM_auto_26k667_1s_two_modes(benchmark::State& s) {
  run(s, two_modes(), settle::IdentifyMethod::automatic);
}
void BM_matrix_pencil_26k667_1s(benchmark::State& s) {
  run(s, one_mode(), settle::IdentifyMethod::matrix_pencil);
}
void BM_nls_26k667_1s(benchmark::State& s) {
  run(s, one_mode(), settle::IdentifyMethod::nls);
}
void BM_log_decrement_26k667_1s(benchmark::State& s) {
  run(s, one_mode(), settle::IdentifyMethod::log_decrement);
}
void BM_two_peak_26k667_1s(benchmark::State& s) {
  run(s, one_mode(), settle::IdentifyMethod::two_peak);
}
void BM_auto_3k_1s_one_mode(benchmark::State& s) {
  static const std::vector<double> x = record({{8.0, 0.015, 0.2}}, 3000.0);
  run(s, x, settle::IdentifyMethod::automatic, 3000.0);
}

}  // namespace

BENCHMARK(BM_auto_26k667_1s_one_mode)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_auto_26k667_1s_two_modes)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_matrix_pencil_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_nls_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_log_decrement_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_two_peak_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_auto_3k_1s_one_mode)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
