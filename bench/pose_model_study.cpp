// The quadratic pose model's variants side by side on the physics-like synthetic arm
// (tests/synthetic_arm.hpp): the paper's plain form (f and ζ fitted directly) against fitting
// 1/f² or ln f (and ln ζ), unweighted and weighted. Each variant is fitted to a paper-like grid
// (axes 1 and 6 fixed, 15° steps, payloads 0, 8, 16 kg), cross-validated on it, and tested on
// random held-out poses and payloads against the law's noise-free truth.
//
// Usage: pose_model_study [SEED]   (prints a Markdown table; docs/pose_model.md quotes it)

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "../tests/synthetic_arm.hpp"
#include "settle/pose_model.hpp"

using namespace settle;

namespace {

struct Variant {
  const char* name;
  QuadraticFitOptions options;
};

QuadraticFitOptions make(TargetTransform f, TargetTransform z, bool weighted) {
  QuadraticFitOptions o;
  o.frequency_transform = f;
  o.damping_transform = z;
  o.weighted = weighted;
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  const std::uint64_t seed = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 1;
  const auto grid = test::synthetic_grid({0.0, 8.0, 16.0});
  const auto held_out_poses = test::synthetic_random_poses(3000, seed + 1000, 16.0);
  CalibrationDataset truth = test::synthetic_dataset(held_out_poses, 0.0, 0.0, 0);

  double f_lo = 1e9, f_hi = 0, z_lo = 1, z_hi = 0;
  for (const auto& s : truth.samples) {
    f_lo = std::min(f_lo, s.frequency_hz);
    f_hi = std::max(f_hi, s.frequency_hz);
    z_lo = std::min(z_lo, s.damping_ratio);
    z_hi = std::max(z_hi, s.damping_ratio);
  }
  std::printf("grid: %zu poses (%zu per payload), held-out: %zu random poses, seed %llu\n",
              grid.size(), grid.size() / 3, held_out_poses.size(),
              static_cast<unsigned long long>(seed));
  std::printf("held-out truth: f %.2f .. %.2f Hz, zeta %.4f .. %.4f\n\n", f_lo, f_hi, z_lo, z_hi);

  const Variant variants[] = {
      {"paper: f, zeta", QuadraticFitOptions::paper()},
      {"1/f^2, zeta", make(TargetTransform::inverse_square, TargetTransform::identity, false)},
      {"1/f^2, zeta, weighted",
       make(TargetTransform::inverse_square, TargetTransform::identity, true)},
      {"f, zeta, weighted", make(TargetTransform::identity, TargetTransform::identity, true)},
      {"ln f, ln zeta (default)", QuadraticFitOptions{}},
      {"ln f, ln zeta, weighted", make(TargetTransform::log, TargetTransform::log, true)},
  };
  struct Noise {
    const char* name;
    double f, z;
  };
  const Noise noises[] = {{"noise-free", 0.0, 0.0}, {"noise 0.2 % f, 5 % zeta", 0.002, 0.05}};
  for (const Noise& noise : noises) {
    const CalibrationDataset data = test::synthetic_dataset(grid, noise.f, noise.z, seed);
    std::printf("### %s\n\n", noise.name);
    std::printf(
        "| variant | rank | CV f median | CV f P95 | CV zeta median | CV zeta P95 | held-out f "
        "median | held-out f P95 | held-out f max | held-out zeta median | held-out zeta P95 | "
        "f within 2 std | fit ms |\n");
    std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (const Variant& v : variants) {
      if (v.options.weighted && noise.f == 0.0) continue;  // no std to weight by
      const auto t0 = std::chrono::steady_clock::now();
      const QuadraticPoseModel model = fit_quadratic(data, v.options);
      const double fit_ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      const auto cv = cross_validate(data, quadratic_fitter(v.options), {5, seed});
      const PredictionErrorSummary held = evaluate_pose_model(model, truth);
      const auto& c = cv.summary.errors;
      std::printf(
          "| %s | %zu | %.3f %% | %.3f %% | %.2f %% | %.2f %% | %.3f %% | %.3f %% | %.3f %% | %.2f "
          "%% | %.2f %% | %.2f | %.1f |\n",
          v.name, model.rank(), 100 * c.frequency.median, 100 * c.frequency.p95,
          100 * c.damping.median, 100 * c.damping.p95, 100 * held.frequency.median,
          100 * held.frequency.p95, 100 * held.frequency.max, 100 * held.damping.median,
          100 * held.damping.p95, held.frequency.within_2std, fit_ms);
    }
    std::printf("\n");
  }
  return 0;
}
