// Design time per shaper: run `build/bench/bench_design`. Results in docs/performance.md.
#include <benchmark/benchmark.h>

#include "settle/design.hpp"

namespace {

const settle::Mode kMode{10.0, 0.05};

void BM_zv(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::zv(kMode));
}
void BM_zvd(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::zvd(kMode));
}
void BM_zvd_1khz(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::zvd(kMode, 1000.0));
}
void BM_mzv(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::mzv(kMode));
}
void BM_ei_fit(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei_curve_fit(kMode, 0.05));
}
void BM_ei(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei(kMode, 0.05));
}
void BM_ei2(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei2(kMode, 0.05));
}
void BM_ei3(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei3(kMode, 0.05));
}
// On a 33 Hz grid the split EI misses its band and ei() falls back to SI over it.
void BM_ei_33hz(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei(settle::Mode{7.0, 0.01}, 0.05, 33.0));
}
void BM_ei_1khz(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei(kMode, 0.05, 1000.0));
}
void BM_ei2_1khz(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei2(kMode, 0.05, 1000.0));
}
void BM_ei3_1khz(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::ei3(kMode, 0.05, 1000.0));
}

// SI: the shortest positive shaper with V <= 5 % over the band (and damping range).
void si_case(benchmark::State& state, const settle::SiSpec& spec) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::si(spec));
}
const settle::SiSpec kSi1khz{{{8.0, 12.0, 0.05, 0.05}}, 0.05, 1000.0};
const settle::SiSpec kSi250hz{{{8.0, 12.0, 0.05, 0.05}}, 0.05, 250.0};
const settle::SiSpec kSi33hz{{{8.0, 12.0, 0.05, 0.05}}, 0.05, 33.0};
const settle::SiSpec kSiContinuous{{{8.0, 12.0, 0.05, 0.05}}, 0.05, 0.0};
const settle::SiSpec kSiTwoBands{{{8.0, 12.0, 0.02, 0.02}, {25.0, 35.0, 0.03, 0.03}}, 0.05, 1000.0};
const settle::SiSpec kSiDampingRange{{{8.0, 12.0, 0.01, 0.05}}, 0.05, 1000.0};
void BM_si_1khz_pm20(benchmark::State& s) {
  si_case(s, kSi1khz);
}
void BM_si_250hz_pm20(benchmark::State& s) {
  si_case(s, kSi250hz);
}
void BM_si_33hz_pm20(benchmark::State& s) {
  si_case(s, kSi33hz);
}
void BM_si_continuous_pm20(benchmark::State& s) {
  si_case(s, kSiContinuous);
}
void BM_si_1khz_two_bands(benchmark::State& s) {
  si_case(s, kSiTwoBands);
}
void BM_si_1khz_damping_range(benchmark::State& s) {
  si_case(s, kSiDampingRange);
}

}  // namespace

BENCHMARK(BM_zv);
BENCHMARK(BM_zvd);
BENCHMARK(BM_zvd_1khz);
BENCHMARK(BM_mzv);
BENCHMARK(BM_ei_fit);
BENCHMARK(BM_ei);
BENCHMARK(BM_ei2);
BENCHMARK(BM_ei3);
BENCHMARK(BM_ei_1khz);
BENCHMARK(BM_ei2_1khz);
BENCHMARK(BM_ei3_1khz);
BENCHMARK(BM_ei_33hz);
BENCHMARK(BM_si_1khz_pm20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_si_250hz_pm20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_si_33hz_pm20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_si_continuous_pm20)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_si_1khz_two_bands)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_si_1khz_damping_range)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
