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

}  // namespace

BENCHMARK(BM_zv);
BENCHMARK(BM_zvd);
BENCHMARK(BM_zvd_1khz);
BENCHMARK(BM_mzv);
BENCHMARK(BM_ei_fit);
BENCHMARK(BM_ei);
BENCHMARK(BM_ei2);
BENCHMARK(BM_ei3);
BENCHMARK_MAIN();
