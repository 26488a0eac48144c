// Speed of the digital twin: run `build/bench/bench_twin`. The counter `x_realtime` is simulated
// seconds per CPU second (≥ 50 required, goal 100, for the six-axis arm on one core). Results
// in docs/performance.md (## Digital twin).
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "settle/twin.hpp"

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Steps a twin through one simulated second per iteration while J2 and J3 (or the rig's motor)
// swing sinusoidally, so the elastic joints vibrate and cross the stiffness law's segments.
void run_twin(benchmark::State& state, const char* robot_name, double payload_kg,
              double command_rate_hz, double accel_rate_hz, bool every_stage = false,
              double max_step_s = settle::TwinConfig{}.max_step_s) {
  const settle::Robot robot = settle::load_robot(robot_name, payload_kg);
  settle::TwinConfig config;
  config.rigid_terms_every_stage = every_stage;
  config.max_step_s = max_step_s;
  config.command_rate_hz = command_rate_hz;
  config.accelerometer.sample_rate_hz = accel_rate_hz;
  std::vector<double> pose = robot.description().home_rad;
  const std::vector<double> home = pose;
  settle::Twin twin(robot, config, pose);
  const auto periods = static_cast<long>(std::round(command_rate_hz));
  long k = 0;
  double sink = 0;
  for (auto _ : state) {
    for (long i = 0; i < periods; ++i, ++k) {
      const double s =
          10 * kDeg *
          std::sin(2 * std::numbers::pi * 0.5 * static_cast<double>(k) / command_rate_hz);
      pose[0] = home[0] + s;
      if (pose.size() > 2) pose[2] = home[2] - s;
      twin.step(pose);
      sink += twin.sample_acc_mps2().empty() ? 0.0 : twin.sample_acc_mps2()[0];
    }
  }
  benchmark::DoNotOptimize(sink);
  state.counters["x_realtime"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * static_cast<double>(periods) / command_rate_hz,
      benchmark::Counter::kIsRate);
  state.counters["step_us"] = twin.step_s() * 1e6;
}

// The offline path of `settle simulate`: a 1 s move plus 1 s of decay, logged at 26.667 kHz.
void BM_simulate_cr16_2s(benchmark::State& state) {
  const settle::Robot robot = settle::load_robot("cr16", 16);
  const std::vector<double> a = robot.description().home_rad;
  std::vector<double> b = a;
  b[1] -= 20 * kDeg;
  settle::JointCommand cmd;
  cmd.position_rad.assign(a.size(), {});
  for (int i = 0; i <= 500; ++i) {
    const double u = i / 500.0, w = u * u * u * (10 - 15 * u + 6 * u * u);
    cmd.time_s.push_back(i / 500.0);
    for (std::size_t j = 0; j < a.size(); ++j)
      cmd.position_rad[j].push_back(a[j] + w * (b[j] - a[j]));
  }
  for (auto _ : state)
    benchmark::DoNotOptimize(settle::simulate(robot, settle::TwinConfig{}, cmd, 1.0));
  state.counters["x_realtime"] = benchmark::Counter(2.0 * static_cast<double>(state.iterations()),
                                                    benchmark::Counter::kIsRate);
}

void BM_modes_cr16(benchmark::State& state) {
  const settle::Robot robot = settle::load_robot("cr16", 16);
  for (auto _ : state) benchmark::DoNotOptimize(robot.modes(robot.description().home_rad));
}

}  // namespace

// One body, one line per case: robot, payload [kg], command rate [Hz], accelerometer rate [Hz].
BENCHMARK_CAPTURE(run_twin, cr16_16kg_500Hz, "cr16", 16, 500, 26667)->Unit(benchmark::kMillisecond);
// Side by side: plain RK4 (MuJoCo's rigid-body terms at every stage) at the same 1 ms cap, and
// as the twin ran before (plain RK4, 0.5 ms cap).
BENCHMARK_CAPTURE(run_twin, cr16_16kg_500Hz_every_stage, "cr16", 16, 500, 26667, true)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_16kg_500Hz_every_stage_0_5ms, "cr16", 16, 500, 26667, true, 5e-4)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_0kg_500Hz_every_stage, "cr16", 0, 500, 26667, true)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, rig_500Hz_every_stage_0_5ms, "rig", 0, 500, 26667, true, 5e-4)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_16kg_33Hz, "cr16", 16, 33, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_16kg_125Hz, "cr16", 16, 125, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_16kg_1kHz, "cr16", 16, 1000, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_16kg_500Hz_accel_1kHz, "cr16", 16, 500, 1000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_8kg_500Hz, "cr16", 8, 500, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_4kg_500Hz, "cr16", 4, 500, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_1kg_500Hz, "cr16", 1, 500, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_0_5kg_500Hz, "cr16", 0.5, 500, 26667)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, cr16_0kg_500Hz, "cr16", 0, 500, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(run_twin, rig_500Hz, "rig", 0, 500, 26667)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_simulate_cr16_2s)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_modes_cr16)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
