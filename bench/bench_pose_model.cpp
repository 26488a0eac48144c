// Cost of the quadratic pose model on the paper-size synthetic grid (tests/synthetic_arm.hpp,
// 2330 poses × 3 payloads): fit, 5-fold cross-validation, one prediction. Run
// `build/bench/bench_pose_model`. Results in docs/performance.md.
#include <benchmark/benchmark.h>

#include "../tests/synthetic_arm.hpp"
#include "settle/pose_model.hpp"

namespace {

const settle::CalibrationDataset& paper_grid() {
  static const settle::CalibrationDataset data = settle::test::synthetic_dataset(
      settle::test::synthetic_grid({0.0, 8.0, 16.0}), 0.002, 0.05, 1);
  return data;
}

void BM_fit_quadratic(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(settle::fit_quadratic(paper_grid()));
}
void BM_cross_validate_5(benchmark::State& state) {
  const auto fitter = settle::quadratic_fitter();
  for (auto _ : state) {
    benchmark::DoNotOptimize(settle::cross_validate(paper_grid(), fitter, {5, 1}));
  }
}
void BM_predict(benchmark::State& state) {
  const settle::QuadraticPoseModel model = settle::fit_quadratic(paper_grid());
  const settle::JointPose pose{0.0, 0.8, 1.0, -1.0, 0.2, 0.0};
  for (auto _ : state) benchmark::DoNotOptimize(model.predict(pose, 8.0));
}

}  // namespace

BENCHMARK(BM_fit_quadratic)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_cross_validate_5)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_predict)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
