// Streaming shaping: per-tick cost and latency of StreamingShaper::step for 6 joints.
//   build/bench/bench_streaming                       Google Benchmark throughput + latency
//   build/bench/bench_streaming --compare DATA.f64 JOINTS SHAPER.json OUT.f64 [REPEATS]
//     shapes a raw little-endian float64 file (samples × joints, row-major) with a shaper
//     document (settle design --format json) and prints {"seconds", "joint_samples_per_s"}
//     for the best of REPEATS runs (processor time); bench/compare_streaming.py drives it
//     against numpy/scipy.
// Results and the commands behind them: docs/performance.md, "Streaming shaping".

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#if defined(__x86_64__)
#include <x86intrin.h>
#endif

#include "read_f64.hpp"
#include "settle/design.hpp"
#include "settle/io.hpp"
#include "settle/streaming.hpp"

namespace {

constexpr std::size_t kJoints = 6;
constexpr double kRate = 1000.0;

// 3 and 5 impulses, all on the 1 kHz grid: ZVD and three-hump EI of an undamped 10 Hz mode.
settle::Shaper bench_shaper(int impulses) {
  const settle::Mode m{10.0, 0.0};
  return impulses == 3 ? settle::zvd(m, kRate) : settle::ei3(m, 0.05, kRate);
}

// A smooth, changing input for every joint (a table cycled through, so the loads are cheap).
std::vector<double> input_table(std::size_t rows) {
  std::vector<double> t(rows * kJoints);
  for (std::size_t k = 0; k < rows; ++k) {
    for (std::size_t j = 0; j < kJoints; ++j)
      t[k * kJoints + j] = std::sin(2e-3 * static_cast<double>(k) + static_cast<double>(j));
  }
  return t;
}

void BM_StreamingStep(benchmark::State& state) {
  const settle::Shaper s = bench_shaper(static_cast<int>(state.range(0)));
  if (s.impulses.size() != static_cast<std::size_t>(state.range(0))) {
    state.SkipWithError("the shaper does not have the intended number of impulses");
    return;
  }
  settle::StreamingConfig cfg;
  cfg.joints = kJoints;
  cfg.sample_rate_hz = kRate;
  const std::vector<double> table = input_table(4096);
  settle::StreamingShaper filter(cfg, s, std::span<const double>(table.data(), kJoints));
  std::vector<double> out(kJoints);
  std::size_t row = 0;
  for (auto _ : state) {
    filter.step(std::span<const double>(table.data() + row * kJoints, kJoints), out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    row = (row + 1) & 4095;
  }
  state.counters["joint_samples_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * kJoints), benchmark::Counter::kIsRate);
}

// Two segments ringing at once after every switch: the general (clamped superposition) path.
void BM_StreamingStepSwitching(benchmark::State& state) {
  const settle::Shaper a = bench_shaper(3), b = bench_shaper(5);
  settle::StreamingConfig cfg;
  cfg.joints = kJoints;
  cfg.sample_rate_hz = kRate;
  const std::vector<double> table = input_table(4096);
  settle::StreamingShaper filter(cfg, a, std::span<const double>(table.data(), kJoints));
  std::vector<double> out(kJoints);
  std::size_t row = 0;
  bool use_b = true;
  for (auto _ : state) {
    // Switch every 150 ticks: with 100- and 200-sample shapers, two segments are nearly
    // always active.
    if (filter.ticks() % 150 == 0 && filter.next_segment(use_b ? b : a)) use_b = !use_b;
    filter.step(std::span<const double>(table.data() + row * kJoints, kJoints), out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    row = (row + 1) & 4095;
  }
  state.counters["joint_samples_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * kJoints), benchmark::Counter::kIsRate);
}

// A cheap clock for timing single ticks: the time-stamp counter (constant-rate on this class
// of x86 machine, calibrated against steady_clock), or steady_clock elsewhere.
#if defined(__x86_64__)
inline std::uint64_t stamp() {
  unsigned aux = 0;
  return __rdtscp(&aux);
}
double stamps_per_ns() {
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  const std::uint64_t s0 = stamp();
  while (clock::now() - t0 < std::chrono::milliseconds(200)) {
  }
  const std::uint64_t s1 = stamp();
  const auto t1 = clock::now();
  return static_cast<double>(s1 - s0) / std::chrono::duration<double, std::nano>(t1 - t0).count();
}
#else
inline std::uint64_t stamp() {
  return static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
}
double stamps_per_ns() {
  return 1e-9 * std::chrono::steady_clock::period::den / std::chrono::steady_clock::period::num;
}
#endif

// Latency of single ticks over 1e6 ticks: mean, percentiles, the median over 1000-tick windows
// of each window's worst tick, and the maximum, each including one clock read (its cost is
// reported alone as clock_ns). On a shared machine the maximum is set by preemption, not by
// step().
void BM_TickLatency(benchmark::State& state) {
  const settle::Shaper s = bench_shaper(static_cast<int>(state.range(0)));
  settle::StreamingConfig cfg;
  cfg.joints = kJoints;
  cfg.sample_rate_hz = kRate;
  const std::vector<double> table = input_table(4096);
  settle::StreamingShaper filter(cfg, s, std::span<const double>(table.data(), kJoints));
  std::vector<double> out(kJoints);
  constexpr std::size_t kTicks = 1'000'000;
  std::vector<std::uint64_t> cycles(kTicks), clock_cycles(kTicks);
  const double per_ns = stamps_per_ns();
  for (auto _ : state) {
    for (std::size_t k = 0; k < kTicks; ++k) {
      const std::uint64_t t0 = stamp();
      filter.step(std::span<const double>(table.data() + (k & 4095) * kJoints, kJoints), out);
      benchmark::DoNotOptimize(out.data());
      const std::uint64_t t1 = stamp();
      const std::uint64_t t2 = stamp();
      cycles[k] = t1 - t0;
      clock_cycles[k] = t2 - t1;
    }
  }
  auto ns = [&](std::uint64_t c) { return static_cast<double>(c) / per_ns; };
  double sum = 0.0, clock_sum = 0.0;
  for (std::size_t k = 0; k < kTicks; ++k) {
    sum += ns(cycles[k]);
    clock_sum += ns(clock_cycles[k]);
  }
  // The worst tick of each window of 1000 (one second of a 1 kHz loop); the median window
  // shows the worst case when the operating system did not preempt the loop.
  std::vector<std::uint64_t> window_max;
  for (std::size_t w = 0; w < kTicks; w += 1000)
    window_max.push_back(*std::max_element(cycles.begin() + w, cycles.begin() + w + 1000));
  std::nth_element(window_max.begin(), window_max.begin() + window_max.size() / 2,
                   window_max.end());
  state.counters["window_max_median_ns"] = ns(window_max[window_max.size() / 2]);
  std::sort(cycles.begin(), cycles.end());
  state.counters["mean_ns"] = sum / kTicks;
  state.counters["p99_ns"] = ns(cycles[kTicks * 99 / 100]);
  state.counters["p99_9_ns"] = ns(cycles[kTicks * 999 / 1000]);
  state.counters["p99_99_ns"] = ns(cycles[kTicks * 9999 / 10000]);
  state.counters["max_ns"] = ns(cycles.back());
  state.counters["clock_ns"] = clock_sum / kTicks;
}

int compare(int argc, char** argv) {
  if (argc < 6) {
    std::cerr << "usage: bench_streaming --compare DATA.f64 JOINTS SHAPER.json OUT.f64 [REPEATS]\n";
    return 2;
  }
  const std::size_t joints = std::stoul(argv[3]);
  const int repeats = argc > 6 ? std::stoi(argv[6]) : 5;
  const auto read = bench::read_f64(argv[2]);
  if (!read || joints == 0) {
    std::cerr << "cannot read " << argv[2] << "\n";
    return 3;
  }
  const std::vector<double>& x = *read;
  const std::size_t samples = x.size() / joints;
  std::ifstream js(argv[4]);
  std::stringstream text;
  text << js.rdbuf();
  const settle::Shaper s = settle::shaper_from_json(text.str(), argv[4]);
  settle::StreamingConfig cfg;
  cfg.joints = joints;
  cfg.sample_rate_hz = s.sample_rate_hz;
  cfg.max_delay_samples = static_cast<std::size_t>(std::llround(s.duration_s() * s.sample_rate_hz));
  cfg.max_impulses = s.impulses.size();
  std::vector<double> y(x.size());
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    settle::StreamingShaper filter(cfg, s, std::span<const double>(x.data(), joints));
    // Processor time, not wall time: the machine may be shared (the Python side does the same).
    const std::clock_t t0 = std::clock();
    for (std::size_t k = 0; k < samples; ++k) {
      filter.step(std::span<const double>(x.data() + k * joints, joints),
                  std::span<double>(y.data() + k * joints, joints));
    }
    const std::clock_t t1 = std::clock();
    best = std::min(best, static_cast<double>(t1 - t0) / CLOCKS_PER_SEC);
  }
  std::ofstream out(argv[5], std::ios::binary);
  out.write(reinterpret_cast<const char*>(y.data()),
            static_cast<std::streamsize>(y.size() * sizeof(double)));
  std::printf(
      "{\"samples\": %zu, \"joints\": %zu, \"impulses\": %zu, \"seconds\": %.9g, "
      "\"joint_samples_per_s\": %.6g}\n",
      samples, joints, s.impulses.size(), best, static_cast<double>(samples * joints) / best);
  return 0;
}

}  // namespace

BENCHMARK(BM_StreamingStep)->Arg(3)->Arg(5);
BENCHMARK(BM_StreamingStepSwitching);
BENCHMARK(BM_TickLatency)->Arg(3)->Arg(5)->Iterations(1)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "--compare") return compare(argc, argv);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
