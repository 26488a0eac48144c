// Identification time: run `build/bench/bench_identify`. Results in docs/performance.md.
// The target: 1 s of the paper's 26.667 kHz accelerometer data identified in ≤ 2 ms.
//
//   build/bench/bench_identify --compare RECORDS.f64 SAMPLES RATE_HZ [REPEATS]
//     identifies each record of SAMPLES doubles (little-endian, back to back) with the
//     defaults and prints one JSON line per record: the dominant mode and the best processor
//     time of REPEATS calls; bench/compare_identify_scipy.py drives it.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "read_f64.hpp"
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

int compare(int argc, char** argv) {
  if (argc < 5) {
    std::cerr << "usage: bench_identify --compare RECORDS.f64 SAMPLES RATE_HZ [REPEATS]\n";
    return 2;
  }
  const std::size_t samples = std::stoul(argv[3]);
  const double rate_hz = std::stod(argv[4]);
  const int repeats = argc > 5 ? std::stoi(argv[5]) : 5;
  const auto records = bench::read_f64(argv[2]);
  if (!records || samples == 0) {
    std::cerr << "cannot read " << argv[2] << "\n";
    return 3;
  }
  const std::vector<double>& all = *records;
  for (std::size_t start = 0; start + samples <= all.size(); start += samples) {
    const std::vector<double> x(all.begin() + static_cast<std::ptrdiff_t>(start),
                                all.begin() + static_cast<std::ptrdiff_t>(start + samples));
    settle::IdentifyResult r;
    double best = 1e300;
    for (int k = 0; k < repeats; ++k) {
      // Processor time, as the Python side measures its own.
      const std::clock_t t0 = std::clock();
      r = settle::identify(x, rate_hz, settle::IdentifyOptions{});
      const std::clock_t t1 = std::clock();
      best = std::min(best, static_cast<double>(t1 - t0) / CLOCKS_PER_SEC);
    }
    if (!r.ok()) {
      std::printf("{\"ok\": false, \"seconds\": %.9g}\n", best);
      continue;
    }
    const settle::IdentifiedMode* m = &r.modes.front();
    for (const settle::IdentifiedMode& c : r.modes) {
      if (c.dominant) m = &c;
    }
    std::printf(
        "{\"ok\": true, \"frequency_hz\": %.17g, \"damping_ratio\": %.17g, \"seconds\": %.9g}\n",
        m->frequency_hz, m->damping_ratio, best);
  }
  return 0;
}

}  // namespace

BENCHMARK(BM_auto_26k667_1s_one_mode)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_auto_26k667_1s_two_modes)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_matrix_pencil_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_nls_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_log_decrement_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_two_peak_26k667_1s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_auto_3k_1s_one_mode)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--compare") return compare(argc, argv);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
