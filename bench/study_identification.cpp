// Monte Carlo study of the identification estimators against the Cramér–Rao bound.
//
//   build/bench/study_identification [--trials N] [--seed S] > study.md
//
// For every estimator and SNR from 0 to 40 dB it prints the bias and the RMSE over √CRLB of
// frequency and damping, the fraction of failures (no mode within 20 % of the truth) and how
// well the reported standard deviations match the observed spread. Scenarios:
//   A  one mode, 10 Hz, ζ = 0.02, 1 s at 3 kHz, unknown offset (1 g), Gaussian noise;
//   B  A plus a second mode at 13 Hz, ζ = 0.03, half the amplitude (the close second mode
//      that biases peak-based methods);
//   C  the paper's sensor: one mode, 8 Hz, ζ = 0.015, 1 s at 26.667 kHz, 0.2 g amplitude,
//      gravity offset 0.98 g, quantised to 0.488 mg/LSB.
// SNR = 10 log10(A² / 2σ²) of the dominant mode at t = 0. The bound is the exact inverse
// Fisher information of all parameters (offset included) for the record as sampled
// (settle::cramer_rao_bound), with σ² + q²/12 as the noise variance when quantised.
// Results: docs/identification.md.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "settle/identify.hpp"

namespace {

using settle::IdentifiedMode;
using settle::IdentifyMethod;

struct Truth {
  double frequency_hz, damping_ratio, amplitude, phase_rad;
};

struct Scenario {
  const char* name;
  const char* description;
  double rate_hz;
  double duration_s;
  double offset;
  double quantum;
  std::vector<Truth> modes;
};

std::vector<double> synthesize(const Scenario& sc, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  const auto n = static_cast<std::size_t>(sc.rate_hz * sc.duration_s);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / sc.rate_hz;
    double v = sc.offset;
    for (const Truth& m : sc.modes) {
      const double wn = 2.0 * std::numbers::pi * m.frequency_hz;
      const double wd = wn * std::sqrt(1.0 - m.damping_ratio * m.damping_ratio);
      v += m.amplitude * std::exp(-m.damping_ratio * wn * t) * std::cos(wd * t + m.phase_rad);
    }
    v += noise(rng);
    if (sc.quantum > 0.0) v = std::round(v / sc.quantum) * sc.quantum;
    x[i] = v;
  }
  return x;
}

struct Stats {
  std::size_t trials = 0, failures = 0;
  double sum_df = 0, sum_df2 = 0, sum_dz = 0, sum_dz2 = 0, sum_sf2 = 0, sum_sz2 = 0;
};

}  // namespace

int main(int argc, char** argv) {
  std::size_t trials = 200;
  std::uint64_t seed = 20261213;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--trials") trials = std::strtoull(argv[i + 1], nullptr, 10);
    if (a == "--seed") seed = std::strtoull(argv[i + 1], nullptr, 10);
  }
  const std::vector<Scenario> scenarios = {
      {"A",
       "one mode 10 Hz, zeta 0.02, 1 s at 3 kHz, offset 1",
       3000.0,
       1.0,
       1.0,
       0.0,
       {{10.0, 0.02, 1.0, 0.4}}},
      {"B",
       "10 Hz zeta 0.02 plus 13 Hz zeta 0.03 at half amplitude, 1 s at 3 kHz",
       3000.0,
       1.0,
       1.0,
       0.0,
       {{10.0, 0.02, 1.0, 0.4}, {13.0, 0.03, 0.5, -1.1}}},
      {"C",
       "one mode 8 Hz, zeta 0.015, 0.2 g, 1 s at 26.667 kHz, 0.98 g offset, 0.488 mg/LSB",
       26667.0,
       1.0,
       0.98,
       0.488e-3,
       {{8.0, 0.015, 0.2, 1.0}}},
  };
  const double snrs[] = {0, 5, 10, 15, 20, 25, 30, 35, 40};
  std::printf("Monte Carlo: %zu trials per point, seed %llu.\n", trials,
              static_cast<unsigned long long>(seed));
  for (const Scenario& sc : scenarios) {
    std::printf("\n### Scenario %s: %s\n\n", sc.name, sc.description);
    std::printf(
        "| method | SNR dB | fail %% | f bias %% | f RMSE/√CRLB | f std/RMSE | ζ bias %% | ζ "
        "RMSE/√CRLB | ζ std/RMSE |\n|---|---|---|---|---|---|---|---|---|\n");
    const Truth& dom = sc.modes.front();
    for (IdentifyMethod method : settle::kAllIdentifyMethods) {
      for (double snr : snrs) {
        const double sigma = dom.amplitude / std::sqrt(2.0 * std::pow(10.0, snr / 10.0));
        std::vector<IdentifiedMode> truth;
        for (const Truth& m : sc.modes)
          truth.push_back({m.frequency_hz, m.damping_ratio, m.amplitude, m.phase_rad});
        const double noise = std::sqrt(sigma * sigma + sc.quantum * sc.quantum / 12.0);
        const auto bound = settle::cramer_rao_bound(
            truth, sc.rate_hz, static_cast<std::size_t>(sc.rate_hz * sc.duration_s), noise);
        std::mt19937_64 rng(seed + static_cast<std::uint64_t>(snr));
        Stats st;
        settle::IdentifyOptions options;
        options.method = method;
        for (std::size_t k = 0; k < trials; ++k) {
          const std::vector<double> x = synthesize(sc, sigma, rng);
          const settle::IdentifyResult r = settle::identify(x, sc.rate_hz, options);
          ++st.trials;
          const IdentifiedMode* best = nullptr;
          for (const IdentifiedMode& m : r.modes) {
            if (std::abs(m.frequency_hz - dom.frequency_hz) < 0.2 * dom.frequency_hz &&
                (!best || std::abs(m.frequency_hz - dom.frequency_hz) <
                              std::abs(best->frequency_hz - dom.frequency_hz)))
              best = &m;
          }
          if (!r.ok() || !best) {
            ++st.failures;
            continue;
          }
          const double df = best->frequency_hz - dom.frequency_hz;
          const double dz = best->damping_ratio - dom.damping_ratio;
          st.sum_df += df;
          st.sum_df2 += df * df;
          st.sum_dz += dz;
          st.sum_dz2 += dz * dz;
          st.sum_sf2 += best->frequency_std_hz * best->frequency_std_hz;
          st.sum_sz2 += best->damping_std * best->damping_std;
        }
        const double ok = static_cast<double>(st.trials - st.failures);
        const double fail =
            100.0 * static_cast<double>(st.failures) / static_cast<double>(st.trials);
        if (ok < 2) {
          std::printf("| %s | %.0f | %.0f | – | – | – | – | – | – |\n",
                      std::string(settle::to_string(method)).c_str(), snr, fail);
          continue;
        }
        const double rmse_f = std::sqrt(st.sum_df2 / ok), rmse_z = std::sqrt(st.sum_dz2 / ok);
        std::printf("| %s | %.0f | %.0f | %+.4f | %.2f | %.2f | %+.2f | %.2f | %.2f |\n",
                    std::string(settle::to_string(method)).c_str(), snr, fail,
                    100.0 * st.sum_df / ok / dom.frequency_hz, rmse_f / bound[0].frequency_std_hz,
                    std::sqrt(st.sum_sf2 / ok) / rmse_f, 100.0 * st.sum_dz / ok / dom.damping_ratio,
                    rmse_z / bound[0].damping_std, std::sqrt(st.sum_sz2 / ok) / rmse_z);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
