#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <iostream>
#include <numbers>
#include <random>

#include "../src/identify_detail.hpp"  // the filter and the stages are tested directly
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "test_support.hpp"

using namespace settle;
using test::message_of;

namespace {

constexpr double kPi = std::numbers::pi;
// The paper's sensor (Table 2): 26.667 kHz, 0.488 mg/LSB; signals below are in g.
constexpr double kPaperRate = 26667.0;
constexpr double kLsb = 0.488e-3;

struct TrueMode {
  double frequency_hz, damping_ratio, amplitude, phase_rad;
};

double decay_value(const std::vector<TrueMode>& modes, double t) {
  double v = 0.0;
  for (const TrueMode& m : modes) {
    const double wn = 2.0 * kPi * m.frequency_hz;
    const double wd = wn * std::sqrt(1.0 - m.damping_ratio * m.damping_ratio);
    v += m.amplitude * std::exp(-m.damping_ratio * wn * t) * std::cos(wd * t + m.phase_rad);
  }
  return v;
}

// A free decay sampled uniformly from t = 0: offset + modes + white noise of standard
// deviation `noise`, quantised to `lsb` (0: not quantised).
std::vector<double> decay(const std::vector<TrueMode>& modes, double rate_hz, double duration_s,
                          double offset, double noise, double lsb, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  const auto n = static_cast<std::size_t>(rate_hz * duration_s);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    double v = offset + decay_value(modes, static_cast<double>(i) / rate_hz) + noise * gauss(rng);
    if (lsb > 0.0) v = std::round(v / lsb) * lsb;
    x[i] = v;
  }
  return x;
}

// Noise standard deviation for an SNR [dB] of a mode of amplitude A: SNR = 10 log10(A²/2σ²).
double noise_for(double amplitude, double snr_db) {
  return amplitude / std::sqrt(2.0 * std::pow(10.0, snr_db / 10.0));
}

// The identified mode closest in frequency to `f` (nullptr if none within 10 %).
const IdentifiedMode* near(const IdentifyResult& r, double f) {
  const IdentifiedMode* best = nullptr;
  for (const IdentifiedMode& m : r.modes) {
    if (std::abs(m.frequency_hz - f) < 0.1 * f &&
        (!best || std::abs(m.frequency_hz - f) < std::abs(best->frequency_hz - f)))
      best = &m;
  }
  return best;
}

// The measured cantilever decays and the band their first bending mode lies in.
std::filesystem::path measured_dir() {
  return std::filesystem::path(SETTLE_SHARED_DATA_DIR) / "free-decay";
}
// The measured recordings are not part of the repository: a test that needs them is skipped
// where they are absent, but fails when SETTLE_REQUIRE_DATA=1 says they must be there (.ci/run).
#define SETTLE_NEED_MEASURED_DATA(dir)                                                  \
  if (!std::filesystem::exists((dir) / "cantilever_steel_2048hz.csv")) {                \
    const char* required = std::getenv("SETTLE_REQUIRE_DATA");                          \
    if (required != nullptr && std::string(required) == "1")                            \
      FAIL() << "measured data not present in " << (dir) << " (SETTLE_REQUIRE_DATA=1)"; \
    GTEST_SKIP() << "measured data not present in " << (dir);                           \
  }
struct Beam {
  const char* file;
  double f_lo, f_hi;
};

}  // namespace

// Reference: the single-mode bound in Yao & Pandit's asymptotic form (for
// A e^{−αn} cos(ωn + φ) in white noise, offset known): var(α̂) ≈ var(ω̂) ≈
// 2σ² S0 / (A² (S0 S2 − S1²)), S_k = Σ n^k e^{−2αn}, per sample. The exact inverse Fisher
// information must agree to within the approximation's neglected oscillating terms.
TEST(IdentifyCrlb, MatchesTheAsymptoticClosedForm) {
  const double rate = 1000.0, f = 10.0, zeta = 0.02, amplitude = 1.0, sigma = 0.05;
  const std::size_t n = 2000;
  const double wn = 2.0 * kPi * f;
  const double alpha = zeta * wn / rate;  // per sample
  double s0 = 0, s1 = 0, s2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double w = std::exp(-2.0 * alpha * static_cast<double>(i));
    s0 += w;
    s1 += static_cast<double>(i) * w;
    s2 += static_cast<double>(i) * static_cast<double>(i) * w;
  }
  const double var = 2.0 * sigma * sigma * s0 / (amplitude * amplitude * (s0 * s2 - s1 * s1));
  const double std_omega_rad_s = std::sqrt(var) * rate;  // ω per sample → rad/s
  const double std_f = std_omega_rad_s / (2.0 * kPi);
  const double std_zeta = std::sqrt(var) * rate / wn;  // ζ = α / ω_n
  const std::vector<IdentifiedMode> truth{{f, zeta, amplitude, 0.3}};
  const auto bound = cramer_rao_bound(truth, rate, n, sigma, false);
  ASSERT_EQ(bound.size(), 1u);
  EXPECT_NEAR(bound[0].frequency_std_hz / std_f, 1.0, 0.02);
  EXPECT_NEAR(bound[0].damping_std / std_zeta, 1.0, 0.02);
  // An unknown offset costs a little information, never gains any.
  const auto with_offset = cramer_rao_bound(truth, rate, n, sigma, true);
  EXPECT_GE(with_offset[0].frequency_std_hz, bound[0].frequency_std_hz * (1 - 1e-9));
  EXPECT_GE(with_offset[0].damping_std, bound[0].damping_std * (1 - 1e-9));
  // Bound scales with σ exactly.
  const auto doubled = cramer_rao_bound(truth, rate, n, 2.0 * sigma, false);
  EXPECT_NEAR(doubled[0].frequency_std_hz / bound[0].frequency_std_hz, 2.0, 1e-9);
}

// ---- stages of one identification, called directly (identify_detail.hpp) ---------------------

namespace {

// The samples stage 7 makes of a noise-free record of the components, unfiltered, at `rate`.
detail::FitSamples unfiltered_samples(const std::vector<detail::Component>& comps, double rate,
                                      std::size_t n) {
  detail::FitSamples s;
  s.grid.rate_hz = rate;
  for (std::size_t j = 0; j < n; ++j) {
    const double tau = static_cast<double>(j) / rate;
    double y = 0.0;
    for (const detail::Component& c : comps)
      y += std::exp(-c.sigma * tau) *
           (c.a * std::cos(c.omega * tau) + c.b * std::sin(c.omega * tau));
    s.grid.tau.push_back(tau);
    s.grid.y.push_back(y);
  }
  s.fitted = s.grid;
  s.end = n;
  return s;
}

detail::Decimator no_filter(double rate) {
  detail::Decimator d;
  d.taps = {1.0};
  d.rate_hz = rate;
  return d;
}

}  // namespace

// Stage 3 on non-uniform stamps (every tenth sample 1 % of the interval late, beyond the 0.1 %
// of printed stamps): a cubic resampling at the median interval, exact for a cubic polynomial.
// On uniform stamps the record is the input itself, at (N − 1) / (t_N−1 − t_0).
TEST(IdentifyStages, UniformRecordResamplesNonUniformStampsExactlyForACubic) {
  const double h = 1e-3;
  const auto cubic = [](double t) { return 0.3 - 1.2 * t + 0.7 * t * t + 0.25 * t * t * t; };
  std::vector<double> stamps, values;
  for (std::size_t k = 0; k < 2000; ++k) {
    stamps.push_back(static_cast<double>(k) * h + (k % 10 == 5 ? 0.01 * h : 0.0));
    values.push_back(cubic(stamps.back()));
  }
  const detail::TimeAxis t(stamps);
  const detail::UniformRecord r = detail::uniform_record(t, values, 100, 1900);
  EXPECT_FALSE(r.uniform);
  EXPECT_NEAR(r.rate, 1.0 / h, 1e-6 / h);
  EXPECT_EQ(r.size, r.resampled.size());
  EXPECT_EQ(r.size,
            static_cast<std::size_t>(std::floor((stamps[1899] - stamps[100]) * r.rate)) + 1);
  for (std::size_t k = 0; k < r.size; ++k)
    EXPECT_NEAR(r.samples()[k], cubic(stamps[100] + static_cast<double>(k) / r.rate), 1e-12) << k;

  const detail::TimeAxis grid(values.size(), 1.0 / h);
  const detail::UniformRecord u = detail::uniform_record(grid, values, 100, 1900);
  EXPECT_TRUE(u.uniform);
  EXPECT_EQ(u.samples().data(), values.data() + 100);
  EXPECT_EQ(u.size, 1800u);
  EXPECT_NEAR(u.rate, 1.0 / h, 1e-9 / h);
}

// Stage 3 refuses a record whose stamps have a gap rather than resample across it (fuzz_identify
// found a 7.2e7 s jump in 0.002 s steps that asked for 3.6e10 samples), and still resamples one
// with a third of its samples dropped.
TEST(IdentifyStages, UniformRecordRefusesAGapButNotDroppedSamples) {
  std::vector<double> stamps, values;
  for (std::size_t k = 0; k < 300; ++k) {
    if (k % 3 == 1) continue;  // every third sample lost
    stamps.push_back(2e-3 * static_cast<double>(k) + (k % 7 == 0 ? 1e-5 : 0.0));
    values.push_back(std::sin(40.0 * stamps.back()));
  }
  const detail::UniformRecord dropped =
      detail::uniform_record(detail::TimeAxis(stamps), values, 0, stamps.size());
  EXPECT_FALSE(dropped.uniform);
  EXPECT_GE(dropped.size, stamps.size() / 2);  // on the median step
  stamps.push_back(7.2e7);
  values.push_back(0.0);
  const std::string why = message_of(
      [&] { (void)detail::uniform_record(detail::TimeAxis(stamps), values, 0, stamps.size()); });
  EXPECT_NE(why.find("time jumps by 7.2e+07 s at sample 200"), std::string::npos) << why;
  EXPECT_NE(why.find("--start-s, --end-s"), std::string::npos) << why;
  // Through identify() it is the same InvalidData; with the window before the gap it works.
  EXPECT_THROW((void)identify(stamps, values), InvalidData);
  IdentifyOptions o;
  o.end_s = 0.59;
  EXPECT_NO_THROW((void)identify(stamps, values, o));
}

// Stage 8's end of the window: a decay A e^{−σt} meets the floor r · s √(2 B / rate) of its
// bandwidth B = max(σ/π, 1/T) at t = ln(A / floor) / σ; the window keeps the samples up to
// there, and ends at the input sample there. A line that does not decay leaves it whole.
TEST(IdentifyStages, EndWindowCutsWhereTheEnvelopeMeetsTheNoiseFloor) {
  const double rate = 1000.0, sigma = 2.0, amplitude = 0.5, floor_std = 0.005, ratio = 2.0;
  const std::size_t n = 5000;
  const std::vector<detail::Component> decaying{{sigma, 2.0 * kPi * 10.0, 0.3, -0.4}};
  detail::FitSamples s = unfiltered_samples(decaying, rate, n);
  const double window_s = static_cast<double>(n - 1) / rate;
  const double floor =
      ratio * floor_std * std::sqrt(2.0 * std::max(sigma / kPi, 1.0 / window_s) / rate);
  const double t_cut = std::log(amplitude / floor) / sigma;
  const auto kept = static_cast<std::size_t>(std::floor(t_cut * rate)) + 1;
  ASSERT_GT(kept, 24u);
  ASSERT_LT(kept, n * 9 / 10);
  detail::ModelFit fit;
  fit.components = decaying;
  const detail::TimeAxis t(n, rate);
  ASSERT_TRUE(detail::end_window(s, fit, floor_std, ratio, t, no_filter(rate), rate));
  EXPECT_EQ(s.fitted.size(), kept);
  EXPECT_EQ(s.grid.size(), kept);
  EXPECT_EQ(s.end, kept);
  EXPECT_NEAR(s.fitted.tau.back(), static_cast<double>(kept - 1) / rate, 1e-12);

  detail::FitSamples whole = unfiltered_samples(decaying, rate, n);
  fit.components = {{0.0, 2.0 * kPi * 10.0, 0.3, -0.4}};
  EXPECT_FALSE(detail::end_window(whole, fit, floor_std, ratio, t, no_filter(rate), rate));
  EXPECT_EQ(whole.fitted.size(), n);
  EXPECT_EQ(whole.end, n);
}

// Stage 9 on a fit of two components e^{−στ}(a cos ωτ + b sin ωτ): the decaying one is the mode
// f = √(σ² + ω²) / 2π, ζ = σ / 2πf, A = |a − ib|, φ = arg(a − ib), displacement A / (2πf)²,
// dominant; the one with σ = 0 is a persistent line, no mode.
TEST(IdentifyStages, ClassifyTurnsComponentsIntoModesAndPersistentLines) {
  const double rate = 1000.0, fn = 10.0, zeta = 0.02, wn = 2.0 * kPi * fn;
  const detail::Component mode{zeta * wn, wn * std::sqrt(1.0 - zeta * zeta), 0.3, 0.4};
  const detail::Component line{0.0, 2.0 * kPi * 50.0, 0.01, 0.0};
  detail::Estimate e;
  e.fit.components = {mode, line};
  e.fit.covariance = Eigen::MatrixXd::Identity(9, 9) * 1e-14;
  e.fit.noise_var = 1e-8;
  e.floor_std = 1e-4;
  const detail::FitSamples s = unfiltered_samples(e.fit.components, rate, 3000);
  detail::Band band;
  band.report_high_hz = 100.0;
  band.decimator = no_filter(rate);
  const detail::Outcome out = detail::classify(s, e, band, IdentifyOptions{}, 1e-4);
  ASSERT_EQ(out.modes.size(), 1u);
  const IdentifiedMode& m = out.modes[0];
  EXPECT_NEAR(m.frequency_hz, fn, 1e-12);
  EXPECT_NEAR(m.damping_ratio, zeta, 1e-14);
  EXPECT_NEAR(m.amplitude, 0.5, 1e-14);
  EXPECT_NEAR(m.phase_rad, std::atan2(-0.4, 0.3), 1e-14);
  EXPECT_NEAR(m.displacement_amplitude, 0.5 / (wn * wn), 1e-16);
  EXPECT_TRUE(m.dominant);
  ASSERT_EQ(out.persistent.size(), 1u);
  EXPECT_NEAR(out.persistent[0].frequency_hz, 50.0, 1e-12);
  EXPECT_EQ(out.persistent[0].damping_ratio, 0.0);
  EXPECT_FALSE(out.too_few_cycles);
  // Outside the reported band neither counts.
  band.low_hz = 60.0;
  const detail::Outcome above = detail::classify(s, e, band, IdentifyOptions{}, 1e-4);
  EXPECT_TRUE(above.modes.empty());
  EXPECT_TRUE(above.persistent.empty());
}

// The zero-phase FIR maps e^{λt} to H(λ) e^{λt} exactly wherever its support lies inside the
// record: the reason frequency and damping survive band-limiting untouched.
TEST(IdentifyFilter, DecimatorPreservesDampedExponentialsExactly) {
  const double rate = 26667.0;
  const detail::Decimator d = detail::design_decimator(rate, 166, 12.5);
  ASSERT_EQ(d.taps.size() % 2, 1u);
  double sum = 0.0;
  for (double h : d.taps) sum += h;
  EXPECT_NEAR(sum, 1.0, 1e-12);  // the offset passes unchanged
  const std::complex<double> lambda(-1.3, 2.0 * kPi * 9.7);
  const std::complex<double> c(0.2, -0.05);
  std::vector<double> x(20000);
  for (std::size_t i = 0; i < x.size(); ++i)
    x[i] = (c * std::exp(lambda * (static_cast<double>(i) / rate))).real();
  const std::vector<double> y = detail::decimate(x, d);
  const std::complex<double> g = d.gain(lambda);
  EXPECT_NEAR(std::abs(g), 1.0, 2e-3);  // 9.7 Hz lies in the passband
  double worst = 0.0;
  for (std::size_t j = 0; j < y.size(); ++j) {
    const double t = static_cast<double>(j * d.factor + d.delay()) / rate;
    worst = std::max(worst, std::abs(y[j] - (c * g * std::exp(lambda * t)).real()));
  }
  EXPECT_LT(worst, 1e-12);
  // The noise correction (frequency domain: the passband density over the decimated
  // variance, 1 / (D Σh²)) equals the sum of the decimated noise's autocorrelation over all
  // lags (lag domain: Σ_k Σ_m h_m h_{m+kD} / Σh²), the density near DC of a white process.
  double lag0 = 0.0, all_lags = 0.0;
  for (std::size_t m = 0; m < d.taps.size(); ++m) lag0 += d.taps[m] * d.taps[m];
  for (std::size_t k = 0; k * d.factor < d.taps.size(); ++k) {
    double r = 0.0;
    for (std::size_t m = 0; m + k * d.factor < d.taps.size(); ++m)
      r += d.taps[m] * d.taps[m + k * d.factor];
    all_lags += k == 0 ? r : 2.0 * r;
  }
  EXPECT_NEAR(d.noise_correction(), all_lags / lag0, 1e-3 * all_lags / lag0);
  EXPECT_GT(d.noise_correction(), 1.0);  // the transition band thins the noise near Nyquist
  EXPECT_LT(d.noise_correction(), 1.4);
}

// Acceptance: one mode at 3 kHz and at the paper's 26.667 kHz, SNR 20–40 dB, quantised to
// 0.488 mg/LSB, with a gravity offset: frequency within 0.3 %, damping within 8 %, and the
// reported spreads consistent with the errors (within 5 standard deviations).
TEST(IdentifySynthetic, OneModeAtBothRatesWithQuantisationAndGravity) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> uf(6.0, 25.0), uz(0.01, 0.05), ua(0.05, 0.5),
      uphase(-kPi, kPi), uoffset(0.5, 1.0);
  for (double rate : {3000.0, kPaperRate}) {
    for (double snr : {20.0, 30.0, 40.0}) {
      for (int trial = 0; trial < 3; ++trial) {
        const TrueMode m{uf(rng), uz(rng), ua(rng), uphase(rng)};
        const double duration =
            std::clamp(3.0 / (m.damping_ratio * 2.0 * kPi * m.frequency_hz), 1.0, 3.0);
        const auto x =
            decay({m}, rate, duration, uoffset(rng), noise_for(m.amplitude, snr), kLsb, rng);
        const IdentifyResult r = identify(x, rate);
        const std::string what = "rate " + format_number(rate) + " SNR " + format_number(snr) +
                                 " f " + format_number(m.frequency_hz) + " zeta " +
                                 format_number(m.damping_ratio) + ", segment " +
                                 r.segment.to_string() + ", decimation " +
                                 std::to_string(r.decimation) + ": " + r.message;
        ASSERT_TRUE(r.ok()) << what;
        ASSERT_FALSE(r.modes.empty()) << what;
        const IdentifiedMode& got = r.modes.front();
        EXPECT_NEAR(got.frequency_hz, m.frequency_hz, 0.003 * m.frequency_hz) << what;
        EXPECT_NEAR(got.damping_ratio, m.damping_ratio, 0.08 * m.damping_ratio) << what;
        // The amplitude refers to the start of the segment.
        const double envelope = m.amplitude * std::exp(-m.damping_ratio * 2.0 * kPi *
                                                       m.frequency_hz * r.segment.start_s);
        EXPECT_LT(std::abs(got.amplitude - envelope), 5.0 * got.amplitude_std) << what;
        EXPECT_NEAR(got.amplitude, envelope, 0.05 * envelope) << what;
        EXPECT_LT(r.segment.start_s, 0.25 / m.frequency_hz) << what;  // within a quarter cycle
        EXPECT_LT(std::abs(got.frequency_hz - m.frequency_hz), 5.0 * got.frequency_std_hz) << what;
        EXPECT_LT(std::abs(got.damping_ratio - m.damping_ratio), 5.0 * got.damping_std) << what;
        EXPECT_NEAR(r.quantum, kLsb, 1e-12) << what;
        EXPECT_LT(r.misfit, 1.6) << what;
        if (rate == kPaperRate) {
          EXPECT_GT(r.decimation, 50u) << what;
        }
      }
    }
  }
}

// Acceptance: both modes of a two-mode decay within 0.5 % / 15 %, found without being told
// how many there are, and with --modes 2.
TEST(IdentifySynthetic, TwoModesAtBothRates) {
  std::mt19937_64 rng(test::seed() + 1);
  std::uniform_real_distribution<double> uf(6.0, 12.0), uratio(1.8, 3.0), uz(0.01, 0.04),
      uamp(0.3, 0.8), uphase(-kPi, kPi);
  for (double rate : {3000.0, kPaperRate}) {
    for (double snr : {20.0, 30.0, 40.0}) {
      const double f1 = uf(rng);
      const std::vector<TrueMode> truth{{f1, uz(rng), 0.3, uphase(rng)},
                                        {f1 * uratio(rng), uz(rng), 0.3 * uamp(rng), uphase(rng)}};
      const auto x = decay(truth, rate, 2.0, 0.98, noise_for(0.3, snr), kLsb, rng);
      for (std::size_t wanted : {0u, 2u}) {
        IdentifyOptions o;
        o.modes = wanted;
        const IdentifyResult r = identify(x, rate, o);
        ASSERT_TRUE(r.ok()) << r.message;
        ASSERT_EQ(r.modes.size(), 2u)
            << "rate " << rate << " SNR " << snr << " truth " << truth[0].frequency_hz << ", "
            << truth[0].damping_ratio << " / " << truth[1].frequency_hz << ", "
            << truth[1].damping_ratio << ", " << truth[1].amplitude << "; found "
            << (r.modes.empty() ? 0.0 : r.modes[0].frequency_hz) << ", decimation " << r.decimation
            << " " << r.segment.to_string();
        EXPECT_LT(r.modes[0].frequency_hz, r.modes[1].frequency_hz);  // by frequency
        // The lower mode has the larger amplitude here, so the larger displacement too.
        EXPECT_TRUE(r.modes[0].dominant);
        EXPECT_FALSE(r.modes[1].dominant);
        for (const TrueMode& m : truth) {
          const IdentifiedMode* got = near(r, m.frequency_hz);
          ASSERT_NE(got, nullptr) << "no mode near " << m.frequency_hz << " Hz";
          EXPECT_NEAR(got->frequency_hz, m.frequency_hz, 0.005 * m.frequency_hz);
          EXPECT_NEAR(got->damping_ratio, m.damping_ratio, 0.15 * m.damping_ratio);
        }
      }
    }
  }
}

// The reported standard deviations are what the estimates scatter by, and that scatter is
// the Cramér–Rao bound (Monte Carlo, 80 records at 20 dB): consistency of the covariance
// with an independent path (the bound computed from the truth).
TEST(IdentifySynthetic, SpreadMatchesReportedStdAndTheBound) {
  std::mt19937_64 rng(test::seed() + 2);
  const TrueMode m{10.0, 0.02, 1.0, 0.4};
  const double rate = 1000.0, duration = 1.5, sigma = noise_for(1.0, 20.0);
  const auto bound = cramer_rao_bound(std::vector<IdentifiedMode>{{10.0, 0.02, 1.0, 0.4}}, rate,
                                      static_cast<std::size_t>(rate * duration), sigma);
  double se_f = 0, se_z = 0;
  std::vector<double> sd_f, sd_z;
  const int trials = 80;
  for (int k = 0; k < trials; ++k) {
    const IdentifyResult r = identify(decay({m}, rate, duration, 1.0, sigma, 0.0, rng), rate);
    ASSERT_TRUE(r.ok());
    const IdentifiedMode& g = r.modes.front();
    se_f += std::pow(g.frequency_hz - m.frequency_hz, 2);
    se_z += std::pow(g.damping_ratio - m.damping_ratio, 2);
    sd_f.push_back(g.frequency_std_hz);
    sd_z.push_back(g.damping_std);
  }
  // The median reported spread: the Fisher information's, whatever the rare record whose
  // parts scatter beyond their 0.01 % point and whose spread includes it (drift_of).
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    return v[v.size() / 2];
  };
  const double rmse_f = std::sqrt(se_f / trials), rmse_z = std::sqrt(se_z / trials);
  // 80 trials estimate an RMSE to ±8 % (1σ); the bounds allow more than 4σ.
  EXPECT_NEAR(rmse_f / bound[0].frequency_std_hz, 1.0, 0.35);
  EXPECT_NEAR(rmse_z / bound[0].damping_std, 1.0, 0.35);
  EXPECT_NEAR(median(sd_f) / bound[0].frequency_std_hz, 1.0, 0.15);
  EXPECT_NEAR(median(sd_z) / bound[0].damping_std, 1.0, 0.15);
}

// Consistency between independent paths: the same decay sampled at 26.667 kHz (band-limited
// and decimated) and at 1 kHz (fitted as is) gives the same mode, and every estimator agrees
// with the default within what its own spread allows.
TEST(IdentifySynthetic, DecimatedAndDirectPathsAndAllEstimatorsAgree) {
  std::mt19937_64 rng(test::seed() + 3);
  const TrueMode m{9.0, 0.03, 0.3, 1.0};
  const auto fast = decay({m}, kPaperRate, 1.5, 0.98, noise_for(0.3, 35.0), 0.0, rng);
  const auto slow = decay({m}, 1000.0, 1.5, 0.98,
                          noise_for(0.3, 35.0) * std::sqrt(1000.0 / kPaperRate), 0.0, rng);
  const IdentifyResult a = identify(fast, kPaperRate), b = identify(slow, 1000.0);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_GT(a.decimation, 1u);
  EXPECT_EQ(b.decimation, 6u);
  const IdentifiedMode &ma = a.modes.front(), &mb = b.modes.front();
  const double sf = std::hypot(ma.frequency_std_hz, mb.frequency_std_hz);
  const double sz = std::hypot(ma.damping_std, mb.damping_std);
  EXPECT_LT(std::abs(ma.frequency_hz - mb.frequency_hz), 4.0 * sf);
  EXPECT_LT(std::abs(ma.damping_ratio - mb.damping_ratio), 4.0 * sz);
  EXPECT_NEAR(ma.amplitude, mb.amplitude, 0.01 * m.amplitude);
  for (IdentifyMethod method : kAllIdentifyMethods) {
    IdentifyOptions o;
    o.method = method;
    const IdentifyResult r = identify(fast, kPaperRate, o);
    ASSERT_TRUE(r.ok()) << to_string(method) << ": " << r.message;
    EXPECT_EQ(r.method, method);
    const IdentifiedMode& g = r.modes.front();
    EXPECT_LT(std::abs(g.frequency_hz - m.frequency_hz), 5.0 * g.frequency_std_hz)
        << to_string(method);
    EXPECT_LT(std::abs(g.damping_ratio - m.damping_ratio), 5.0 * g.damping_std)
        << to_string(method);
    EXPECT_NEAR(g.frequency_hz, m.frequency_hz, 0.01 * m.frequency_hz) << to_string(method);
  }
}

// Expected outcomes come back as a status, never as a made-up mode.
TEST(IdentifyStatus, WhiteNoiseConstantShortAndPersistentRecordsHaveNoMode) {
  std::mt19937_64 rng(test::seed() + 4);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (std::size_t n : {200u, 3000u, 20000u}) {
    for (int k = 0; k < 2; ++k) {
      std::vector<double> w(n);
      for (double& v : w) v = 0.7 + 0.01 * gauss(rng);
      for (IdentifyMethod method : kAllIdentifyMethods) {
        IdentifyOptions o;
        o.method = method;
        const IdentifyResult r = identify(w, 1000.0, o);
        EXPECT_EQ(r.status, IdentifyStatus::no_decaying_mode)
            << to_string(method) << " n " << n << ": " << r.message;
        EXPECT_TRUE(r.modes.empty());
        EXPECT_FALSE(r.message.empty());
      }
    }
  }
  const IdentifyResult constant = identify(std::vector<double>(500, 0.98), 1000.0);
  EXPECT_EQ(constant.status, IdentifyStatus::no_signal);
  EXPECT_NE(constant.message.find("constant"), std::string::npos);
  std::vector<double> one_lsb(500, 0.98);
  for (std::size_t i = 0; i < one_lsb.size(); i += 3) one_lsb[i] += kLsb;
  EXPECT_EQ(identify(one_lsb, 1000.0).status, IdentifyStatus::no_signal);
  // 1.5 cycles of a decay: not enough to identify it.
  const auto short_decay = decay({{10.0, 0.02, 1.0, 0.0}}, 1000.0, 0.15, 0.0, 0.001, 0.0, rng);
  const IdentifyResult s = identify(short_decay, 1000.0);
  EXPECT_EQ(s.status, IdentifyStatus::too_few_cycles) << s.message;
  EXPECT_TRUE(s.modes.empty());
  // A persistent sinusoid (a mains line) is no decaying mode; it is listed as persistent.
  const auto line = decay({{50.0, 0.0, 0.1, 0.0}}, 2000.0, 2.0, 0.0, 0.002, 0.0, rng);
  const IdentifyResult p = identify(line, 2000.0);
  EXPECT_EQ(p.status, IdentifyStatus::no_decaying_mode) << p.message;
  ASSERT_FALSE(p.persistent.empty());
  EXPECT_NEAR(p.persistent.front().frequency_hz, 50.0, 0.01);
}

// Saturation: an impact that drives the sensor into its range, then the decay. With the
// range given, and detected from the flat run without it, the window starts after it.
TEST(IdentifyRecord, ClippedSamplesAreExcluded) {
  std::mt19937_64 rng(test::seed() + 5);
  // Every sample on the converter's grid, as a real record: rest, rail, decay.
  const double rate = 3000.0, range = std::round(1.5 / kLsb) * kLsb;
  const TrueMode m{12.0, 0.025, 0.4, 0.0};
  std::vector<double> x;
  for (int i = 0; i < 300; ++i) x.push_back(std::round(0.98 / kLsb) * kLsb);  // at rest
  for (int i = 0; i < 30; ++i) x.push_back(range);  // the impact saturates the sensor
  const auto tail = decay({m}, rate, 1.5, 0.98, 0.004, kLsb, rng);
  x.insert(x.end(), tail.begin(), tail.end());
  for (double sensor_range : {range, 0.0}) {
    IdentifyOptions o;
    o.sensor_range = sensor_range;
    const IdentifyResult r = identify(x, rate, o);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_EQ(r.clipped_samples, 30u);
    EXPECT_GE(r.segment.begin, 330u);
    EXPECT_NEAR(r.modes.front().frequency_hz, 12.0, 0.003 * 12.0);
    EXPECT_NEAR(r.modes.front().damping_ratio, 0.025, 0.08 * 0.025);
    EXPECT_NEAR(r.offset, 0.98, 0.002);
  }
}

// Non-uniform time stamps: jittered stamps are resampled (high rate) or fitted as they are
// (low rate) and give the mode as well as uniform ones.
TEST(IdentifyRecord, NonUniformTimeStamps) {
  std::mt19937_64 rng(test::seed() + 6);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3);
  const std::vector<TrueMode> truth{{8.0, 0.02, 0.3, 0.5}};
  for (double rate : {3000.0, 250.0}) {
    std::vector<double> t, x;
    const auto n = static_cast<std::size_t>(rate * 2.0);
    for (std::size_t i = 0; i < n; ++i) {
      const double ti = (static_cast<double>(i) + jitter(rng)) / rate;
      t.push_back(ti);
      x.push_back(0.98 + decay_value(truth, ti) + 0.003 * gauss(rng));
    }
    const IdentifyResult r = identify(t, x);
    ASSERT_TRUE(r.ok()) << r.message;
    EXPECT_TRUE(r.resampled);
    EXPECT_NEAR(r.modes.front().frequency_hz, 8.0, 0.003 * 8.0) << rate;
    EXPECT_NEAR(r.modes.front().damping_ratio, 0.02, 0.08 * 0.02) << rate;
  }
}

// A log with joint commands: two moves, each followed by a stop with its own decay; every
// stop is found where the commanded speed returns to zero and identified on its own.
TEST(IdentifyStops, EachStopOfALogIsFoundAndIdentified) {
  std::mt19937_64 rng(test::seed() + 7);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double rate = 1000.0;
  std::vector<double> t, q1, q2, acc;
  // 0–0.5 s move, rest until 2.5 s, 2.5–3 s move, rest until 5 s.
  const std::vector<TrueMode> first{{9.0, 0.03, 0.2, 0.0}}, second{{14.0, 0.02, 0.15, 1.0}};
  for (int i = 0; i < 5000; ++i) {
    const double ti = i / rate;
    t.push_back(ti);
    auto ramp = [](double s) { return std::clamp(s, 0.0, 1.0); };
    q1.push_back(0.5 * ramp(ti / 0.5) - 0.3 * ramp((ti - 2.5) / 0.5));
    q2.push_back(0.2);  // never moves
    double a = 0.98 + 0.002 * gauss(rng);
    if (ti >= 0.5 && ti < 2.5) a += decay_value(first, ti - 0.5);
    if (ti >= 3.0) a += decay_value(second, ti - 3.0);
    acc.push_back(a);
  }
  const std::vector<std::vector<double>> joints{q1, q2};
  const auto stops = find_stops(t, joints);
  ASSERT_EQ(stops.size(), 2u);
  EXPECT_EQ(stops[0].index, 500u);
  EXPECT_EQ(stops[0].end_index, 2501u);
  EXPECT_EQ(stops[1].index, 3000u);
  EXPECT_EQ(stops[1].end_index, 5000u);
  const auto results = identify_stops(t, acc, joints);
  ASSERT_EQ(results.size(), 2u);
  ASSERT_TRUE(results[0].ok() && results[1].ok());
  EXPECT_NEAR(results[0].modes.front().frequency_hz, 9.0, 0.003 * 9.0);
  EXPECT_NEAR(results[1].modes.front().frequency_hz, 14.0, 0.003 * 14.0);
  EXPECT_GE(results[0].segment.start_s, 0.5);
  EXPECT_LE(results[0].segment.end_s, 2.5);
  EXPECT_GE(results[1].segment.start_s, 3.0);
  // A rest shorter than min_rest_s is no stop.
  StopOptions strict;
  strict.min_rest_s = 2.5;
  EXPECT_TRUE(find_stops(t, joints, strict).empty());
}

// Three axes: the decay lies along a tilted direction, gravity on z; the principal direction
// is found and the projection identified.
TEST(IdentifyAxes, PrincipalDirectionOfThreeAxes) {
  std::mt19937_64 rng(test::seed() + 8);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double rate = 2000.0;
  const double d[3] = {0.6, -0.48, 0.64};  // unit
  const std::vector<TrueMode> truth{{11.0, 0.02, 0.25, 0.2}};
  std::vector<double> t;
  std::vector<std::vector<double>> axes(3);
  for (int i = 0; i < 4000; ++i) {
    const double ti = i / rate, v = decay_value(truth, ti);
    t.push_back(ti);
    const double offsets[3] = {0.05, -0.1, 0.98};
    for (int k = 0; k < 3; ++k)
      axes[k].push_back(std::round((offsets[k] + d[k] * v + 0.003 * gauss(rng)) / kLsb) * kLsb);
  }
  const IdentifyResult r = identify_principal(t, axes);
  ASSERT_TRUE(r.ok()) << r.message;
  ASSERT_EQ(r.direction.size(), 3u);
  EXPECT_GT(std::abs(d[0] * r.direction[0] + d[1] * r.direction[1] + d[2] * r.direction[2]), 0.999);
  EXPECT_NEAR(r.modes.front().frequency_hz, 11.0, 0.003 * 11.0);
  EXPECT_NEAR(r.modes.front().damping_ratio, 0.02, 0.08 * 0.02);
  EXPECT_NEAR(r.modes.front().amplitude, 0.25, 0.02);
  // Per axis: each sees the mode scaled by its direction cosine.
  for (int k = 0; k < 3; ++k) {
    const IdentifyResult a = identify(t, axes[k]);
    ASSERT_TRUE(a.ok());
    EXPECT_NEAR(a.modes.front().amplitude, 0.25 * std::abs(d[k]), 0.02);
  }
}

// Band restriction and mode count: a strong higher mode outside the band is not reported;
// modes come by frequency, the one with the largest displacement (amplitude / ω²) flagged
// dominant, and --modes 1 keeps that one: the 7 Hz mode, though the 40 Hz one has five
// times its acceleration (a sixth of its displacement).
TEST(IdentifyOptions, BandAndModeCount) {
  std::mt19937_64 rng(test::seed() + 9);
  const std::vector<TrueMode> truth{{7.0, 0.02, 0.1, 0.0}, {40.0, 0.01, 0.5, 0.3}};
  const auto x = decay(truth, 3000.0, 2.0, 0.98, 0.002, kLsb, rng);
  const IdentifyResult all = identify(x, 3000.0);
  ASSERT_TRUE(all.ok());
  ASSERT_EQ(all.modes.size(), 2u);
  EXPECT_NEAR(all.modes[0].frequency_hz, 7.0, 0.02);  // by frequency
  EXPECT_NEAR(all.modes[1].frequency_hz, 40.0, 0.1);
  EXPECT_TRUE(all.modes[0].dominant);
  EXPECT_FALSE(all.modes[1].dominant);
  EXPECT_EQ(all.dominant(), &all.modes[0]);
  for (const IdentifiedMode& m : all.modes) {
    const double wn = 2.0 * kPi * m.frequency_hz;
    EXPECT_NEAR(m.displacement_amplitude, m.amplitude / (wn * wn), 1e-12);
  }
  EXPECT_GT(all.modes[1].amplitude, 4.0 * all.modes[0].amplitude);
  IdentifyOptions band;
  band.band_hz = Range{2.0, 15.0};
  const IdentifyResult low = identify(x, 3000.0, band);
  ASSERT_TRUE(low.ok());
  ASSERT_EQ(low.modes.size(), 1u);
  EXPECT_NEAR(low.modes[0].frequency_hz, 7.0, 0.02);
  IdentifyOptions one;
  one.modes = 1;
  const IdentifyResult strongest = identify(x, 3000.0, one);
  ASSERT_EQ(strongest.modes.size(), 1u);
  EXPECT_NEAR(strongest.modes[0].frequency_hz, 7.0, 0.02);
  EXPECT_TRUE(strongest.modes[0].dominant);
  IdentifyOptions none;
  none.band_hz = Range{15.0, 30.0};
  const IdentifyResult empty = identify(x, 3000.0, none);
  EXPECT_EQ(empty.status, IdentifyStatus::no_decaying_mode);
  EXPECT_NE(empty.message.find("between 15 and 30 Hz"), std::string::npos) << empty.message;
}

TEST(IdentifyValues, NamesRoundTripAndValueTypes) {
  for (IdentifyMethod m : kAllIdentifyMethods) EXPECT_EQ(parse_identify_method(to_string(m)), m);
  EXPECT_EQ(to_string(IdentifyMethod::automatic), "auto");
  EXPECT_EQ(to_string(IdentifyStatus::no_decaying_mode), "no-decaying-mode");
  EXPECT_EQ(message_of([] { (void)parse_identify_method("fft"); }),
            "unknown identification method 'fft' (known: auto, matrix-pencil, log-decrement, "
            "two-peak, nls)");
  const IdentifiedMode m{7.85, 0.01, 0.5, 0.25, 1e-3, 2e-4, 1e-2, 40.0, 2e-4, true};
  EXPECT_EQ(m.mode(), (Mode{7.85, 0.01}));
  EXPECT_EQ(m.to_string(),
            "IdentifiedMode{7.85, 0.01, 0.5, 0.25, 0.001, 2e-04, 0.01, 40, 2e-04, true}");
  const IdentifiedMode overdamped{7.85, 1.5};
  EXPECT_THROW((void)overdamped.mode(), InvalidArgument);
  EXPECT_EQ((Segment{0.5, 2.0, 10, 40}).to_string(), "Segment{0.5, 2, 10, 40}");
  EXPECT_EQ((Stop{3, 0.003, 9, 0.008}).to_string(), "Stop{3, 0.003, 9, 0.008}");
}

TEST(IdentifyBadInput, EveryEntryPointRejectsMalformedData) {
  const std::vector<double> t{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17};
  std::vector<double> x(t.size(), 1.0);
  x[3] = 2.0;
  EXPECT_EQ(message_of([&] { identify(std::span(t).first(17), x); }),
            "signal has 18 samples but the time has 17");
  auto bad = x;
  bad[4] = std::nan("");
  EXPECT_EQ(message_of([&] { identify(t, bad); }),
            "signal sample 4 is nan; every sample must be finite");
  EXPECT_THROW(identify(bad, 100.0), InvalidData);
  auto back = t;
  back[5] = 4.0;
  EXPECT_EQ(message_of([&] { identify(back, x); }),
            "time does not increase at sample 5: 4 s after 4 s");
  auto inf_t = t;
  inf_t[2] = INFINITY;
  EXPECT_THROW(identify(inf_t, x), InvalidData);
  EXPECT_EQ(message_of([&] { identify(std::span(x).first(8), 100.0); }),
            "the record has 8 samples; at least 16 are needed");
  EXPECT_EQ(message_of([&] { identify(x, 0.0); }), "sample rate 0 Hz must be finite and > 0");
  EXPECT_THROW(identify(x, -1.0), InvalidArgument);
  const auto with = [&](auto change) {
    IdentifyOptions o;
    change(o);
    return message_of([&] { identify(t, x, o); });
  };
  EXPECT_EQ(with([](IdentifyOptions& o) { o.modes = 33; }),
            "number of modes 33 must be in [0, 32]");
  EXPECT_EQ(with([](IdentifyOptions& o) {
              o.band_hz = Range{5, 2};
            }),
            "identification band 5:2 Hz must satisfy 0 <= LO < HI, finite");
  EXPECT_EQ(with([](IdentifyOptions& o) {
              o.band_hz = Range{-1, 2};
            }),
            "identification band -1:2 Hz must satisfy 0 <= LO < HI, finite");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.start_s = 3.0, o.end_s = 2.0; }),
            "window end 2 s must come after its start 3 s");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.start_s = NAN; }), "window start nan s must be finite");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.start_s = 50.0; }),
            "the window 50 .. 17 s holds no samples of the record (0 .. 17 s)");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.sensor_range = -1; }),
            "sensor range -1 must be finite and >= 0 (0 = detect)");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.quantum = INFINITY; }),
            "quantisation step inf must be finite and >= 0 (0 = detect)");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.samples_per_cycle = 4; }),
            "samples per cycle 4 must be in [8, 40]");
  EXPECT_EQ(with([](IdentifyOptions& o) { o.noise_floor_ratio = 0; }),
            "noise floor ratio 0 must be in (0, 100]");
  // Stops, axes, bound.
  const std::vector<std::vector<double>> joints{std::vector<double>(t.size(), 0.0)};
  const std::vector<std::vector<double>> short_joint{std::vector<double>(3, 0.0)};
  EXPECT_EQ(message_of([&] { find_stops(t, short_joint); }),
            "joint 0 command has 3 samples but the time has 18");
  EXPECT_THROW(find_stops(t, std::vector<std::vector<double>>{}), InvalidData);
  EXPECT_THROW(find_stops(back, joints), InvalidData);
  StopOptions so;
  so.speed_threshold_rad_s = 0.0;
  EXPECT_EQ(message_of([&] { find_stops(t, joints, so); }),
            "stop speed threshold 0 rad/s must be finite and > 0");
  so = {};
  so.min_rest_s = -1.0;
  EXPECT_THROW(find_stops(t, joints, so), InvalidArgument);
  EXPECT_THROW(identify_stops(t, std::span(x).first(5), joints), InvalidData);
  EXPECT_TRUE(find_stops(t, joints).empty());  // never moves: no stop
  const std::vector<std::vector<double>> axes{x, std::vector<double>(5, 0.0)};
  EXPECT_THROW(identify_principal(t, axes), InvalidData);
  EXPECT_THROW(identify_principal(t, std::vector<std::vector<double>>{}), InvalidData);
  EXPECT_EQ(message_of([&] { principal_direction(axes, 0, 3); }),
            "axis 1 has 5 samples, axis 0 has 18");
  EXPECT_THROW(principal_direction(std::vector<std::vector<double>>{x}, 4, 4), InvalidData);
  const std::vector<IdentifiedMode> one{{10.0, 0.02, 1.0, 0.0}};
  EXPECT_EQ(message_of([&] { cramer_rao_bound(one, 1000.0, 100, 0.0); }),
            "noise standard deviation 0 must be finite and > 0");
  EXPECT_THROW(cramer_rao_bound(one, -5.0, 100, 0.1), InvalidArgument);
  EXPECT_THROW(cramer_rao_bound(std::vector<IdentifiedMode>{}, 1000.0, 100, 0.1), InvalidArgument);
  EXPECT_THROW(
      cramer_rao_bound(std::vector<IdentifiedMode>{{10.0, 1.2, 1.0, 0.0}}, 1000.0, 100, 0.1),
      InvalidArgument);
  EXPECT_THROW(
      cramer_rao_bound(std::vector<IdentifiedMode>{{10.0, 0.02, 0.0, 0.0}}, 1000.0, 100, 0.1),
      InvalidArgument);
  EXPECT_EQ(message_of([&] { cramer_rao_bound(one, 1000.0, 5, 0.1); }),
            "5 samples are too few for 1 modes");
}

// The measured cantilever decays (the shared data directory's free-decay/): what settle
// finds for the first bending mode, its stability across the two accelerometers and against
// a shorter window. The beams' frequency rises and their damping falls as the amplitude
// decays (docs/identification.md), so the shorter window, dominated by larger amplitudes,
// sits slightly lower in frequency: the check allows that drift, not more.
TEST(IdentifyMeasured, CantileverBeamsAreStableAcrossChannelsAndWindows) {
  const std::filesystem::path dir = measured_dir();
  SETTLE_NEED_MEASURED_DATA(dir);
  for (const Beam& beam : {Beam{"cantilever_steel_2048hz.csv", 7.7, 8.0},
                           Beam{"cantilever_aluminium_2048hz.csv", 6.7, 7.0}}) {
    const CsvTable table = read_csv(dir / beam.file);
    IdentifiedMode found[2][2];  // [channel][full, first 5 s]
    for (int ch = 0; ch < 2; ++ch) {
      for (int w = 0; w < 2; ++w) {
        IdentifyOptions o;
        o.band_hz = Range{2.0, 15.0};
        if (w == 1) o.end_s = 5.0;
        const IdentifyResult r =
            identify(table.column("time_s"), table.column(ch == 0 ? "acc_1" : "acc_2"), o);
        ASSERT_TRUE(r.ok()) << beam.file << ": " << r.message;
        EXPECT_EQ(r.clipped_samples, ch == 0 ? 1u : 0u) << beam.file;  // the release (README)
        found[ch][w] = r.modes.front();
        const IdentifiedMode& m = found[ch][w];
        std::cout << beam.file << " acc_" << ch + 1 << (w ? " first 5 s" : " full    ")
                  << ": f = " << m.frequency_hz << " ± " << m.frequency_std_hz
                  << " Hz, zeta = " << m.damping_ratio << " ± " << m.damping_std << ", segment "
                  << r.segment.start_s << " .. " << r.segment.end_s << " s, misfit " << r.misfit
                  << '\n';
        EXPECT_GT(m.frequency_hz, beam.f_lo);
        EXPECT_LT(m.frequency_hz, beam.f_hi);
        EXPECT_GT(m.damping_ratio, 0.004);
        EXPECT_LT(m.damping_ratio, 0.015);
      }
    }
    for (int w = 0; w < 2; ++w) {  // the two accelerometers see the same beam
      EXPECT_NEAR(found[0][w].frequency_hz / found[1][w].frequency_hz, 1.0, 0.002) << beam.file;
      EXPECT_NEAR(found[0][w].damping_ratio / found[1][w].damping_ratio, 1.0, 0.15) << beam.file;
    }
    for (int ch = 0; ch < 2; ++ch) {  // a shorter window: the same mode, up to the drift
      EXPECT_NEAR(found[ch][1].frequency_hz / found[ch][0].frequency_hz, 1.0, 0.004) << beam.file;
      EXPECT_NEAR(found[ch][1].damping_ratio / found[ch][0].damping_ratio, 1.0, 0.2) << beam.file;
    }
  }
}

namespace {

// A structure of one mode (relative coordinate y, ÿ + 2ζω ẏ + ω² y = −a_b) on a base of
// acceleration a_b, the accelerometer reading a_b + ÿ; RK4, four steps per sample. Once the
// base rests, the record is a free decay of exactly that mode.
std::vector<double> on_moving_base(const std::vector<double>& base, double rate, double f,
                                   double zeta) {
  std::vector<double> out(base.size());
  const double w = 2.0 * kPi * f, h = 1.0 / (4.0 * rate);
  double y = 0.0, v = 0.0;
  for (std::size_t i = 0; i < base.size(); ++i) {
    const double a = base[i];
    const auto acc = [&](double yy, double vv) { return -a - 2.0 * zeta * w * vv - w * w * yy; };
    out[i] = a + acc(y, v);
    for (int s = 0; s < 4; ++s) {
      const double k1y = v, k1v = acc(y, v);
      const double k2y = v + 0.5 * h * k1v, k2v = acc(y + 0.5 * h * k1y, v + 0.5 * h * k1v);
      const double k3y = v + 0.5 * h * k2v, k3v = acc(y + 0.5 * h * k2y, v + 0.5 * h * k2v);
      const double k4y = v + h * k3v, k4v = acc(y + h * k3y, v + h * k3v);
      y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
      v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
    }
  }
  return out;
}

// A stop: rest, then a deceleration of `peak` whose profile over [t0, t0 + T] is sin² (a ramp
// into and out of it) or trapezoidal with 25 % jerk phases (an S-curve stop).
std::vector<double> stop_profile(double rate, double duration, double t0, double ramp_s,
                                 double peak, bool scurve) {
  std::vector<double> a(static_cast<std::size_t>(rate * duration), 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double s = (static_cast<double>(i) / rate - t0) / ramp_s;
    if (s < 0.0 || s > 1.0) continue;
    a[i] = -peak * (scurve ? std::clamp(std::min(s, 1.0 - s) / 0.25, 0.0, 1.0)
                           : std::pow(std::sin(kPi * s), 2));
  }
  return a;
}

std::vector<double> with_sensor(std::vector<double> x, double noise, double lsb,
                                std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (double& v : x) {
    v += 0.98 + noise * gauss(rng);
    if (lsb > 0.0) v = std::round(v / lsb) * lsb;
  }
  return x;
}

double residual_peak(const std::vector<double>& x, double rate, double from_s, double f) {
  double a = 0.0;
  for (auto i = static_cast<std::size_t>(from_s * rate);
       i < std::min(x.size(), static_cast<std::size_t>((from_s + 1.0 / f) * rate)); ++i)
    a = std::max(a, std::abs(x[i]));
  return a;
}

}  // namespace

// Acceptance: a stop whose deceleration ramps smoothly into the ring-down (47 Hz, ζ 0.03,
// 26.667 kHz, 20 dB of the residual vibration, a motion 100 times larger), and an S-curve
// stop of a 12 Hz mode at 3 kHz: every record identified without a start, the window after
// the motion, damping within 5 % and within 4 reported standard deviations, and over the
// records the reported spreads cover the errors (mean squared normalised error below 3; it
// is about 1 when the spreads are right, 15 for the old window inside the ramp).
TEST(IdentifyStart, RampedAndSCurveStopsFoundWithoutAStart) {
  std::mt19937_64 rng(test::seed() + 10);
  std::uniform_real_distribution<double> uf(0.9, 1.1), uz(0.8, 1.2), ur(0.8, 1.25);
  for (const bool scurve : {false, true}) {
    const double rate = scurve ? 3000.0 : kPaperRate, f0 = scurve ? 12.0 : 47.0,
                 z0 = scurve ? 0.015 : 0.03, duration = scurve ? 2.0 : 1.0;
    double z2 = 0.0;
    const int records = 12;
    for (int k = 0; k < records; ++k) {
      const double f = f0 * uf(rng), zeta = z0 * uz(rng), ramp = 0.15 * ur(rng);
      const double t0 = 0.2, stop = t0 + ramp;
      const std::vector<double> clean =
          on_moving_base(stop_profile(rate, duration, t0, ramp, 0.5, scurve), rate, f, zeta);
      const double noise = noise_for(residual_peak(clean, rate, stop, f), 20.0);
      const IdentifyResult r = identify(with_sensor(clean, noise, kLsb, rng), rate);
      const std::string what = std::string(scurve ? "S-curve" : "sin2") + " record " +
                               std::to_string(k) + ", stop at " + format_number(stop) +
                               " s: " + r.segment.to_string() + " " + r.message;
      ASSERT_TRUE(r.ok()) << what;
      const IdentifiedMode* m = near(r, f);
      ASSERT_NE(m, nullptr) << what;
      EXPECT_GE(r.segment.start_s, stop - 0.5 / f) << what;  // within half a period
      EXPECT_NEAR(m->frequency_hz, f, 0.002 * f) << what;
      EXPECT_NEAR(m->damping_ratio, zeta, 0.05 * zeta) << what;
      EXPECT_LT(std::abs(m->damping_ratio - zeta), 4.0 * m->damping_std) << what;
      z2 += std::pow((m->damping_ratio - zeta) / m->damping_std, 2) +
            std::pow((m->frequency_hz - f) / m->frequency_std_hz, 2);
    }
    EXPECT_LT(z2 / (2.0 * records), 3.0) << (scurve ? "S-curve" : "sin2");
  }
}

// A log with joint commands whose servo lags and settles after the commands stop (the arm is
// not at rest when they do): the decay is found after the settling, and the mode is right.
TEST(IdentifyStart, StopsOfALogWithTheServoSettlingAfterTheCommand) {
  std::mt19937_64 rng(test::seed() + 11);
  const double rate = 3000.0, f = 12.0, zeta = 0.02;
  const double t0 = 0.3, ramp = 0.15, stop = t0 + ramp;
  std::vector<double> base = stop_profile(rate, 2.0, t0, ramp, 0.5, false);
  for (std::size_t i = 0; i < base.size(); ++i) {
    const double t = static_cast<double>(i) / rate - stop;
    if (t >= 0.0) base[i] += 0.05 * std::exp(-t / 0.04);  // the servo settling onto the target
  }
  const std::vector<double> clean = on_moving_base(base, rate, f, zeta);
  const auto acc =
      with_sensor(clean, noise_for(residual_peak(clean, rate, stop, f), 25.0), 0.0, rng);
  std::vector<double> t(acc.size()), q(acc.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    t[i] = static_cast<double>(i) / rate;
    q[i] = std::clamp((t[i] - t0) / ramp, 0.0, 1.0);  // the command: a move ending at the stop
  }
  const std::vector<std::vector<double>> joints{q};
  const auto results = identify_stops(t, acc, joints);
  ASSERT_EQ(results.size(), 1u);
  const IdentifyResult& r = results[0];
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_GE(r.segment.start_s, stop);
  const IdentifiedMode* m = near(r, f);
  ASSERT_NE(m, nullptr);
  EXPECT_NEAR(m->frequency_hz, f, 0.002 * f);
  EXPECT_NEAR(m->damping_ratio, zeta, 0.05 * zeta) << m->to_string();
  EXPECT_LT(std::abs(m->damping_ratio - zeta), 4.0 * m->damping_std) << m->to_string();
}

// Acceptance: two modes within a factor 1.5 and 10 dB (the upper weaker, then the lower),
// and the 8 + 13 Hz pair of equal amplitude: the model-based methods give both within 0.2 %
// and 10 %; the peak methods give a mode right (within 5 of their standard deviations) or say
// why they cannot.
TEST(IdentifySynthetic, CloseAndWeakModesEveryMethodRightOrSaysWhy) {
  std::mt19937_64 rng(test::seed() + 12);
  struct Pair {
    double f1, z1, a1, f2, z2, a2, rate;
  };
  for (const Pair& p : {Pair{8.0, 0.02, 0.3, 12.0, 0.01, 0.095, 3000.0},
                        Pair{8.0, 0.02, 0.095, 12.0, 0.01, 0.3, 3000.0},
                        Pair{8.0, 0.02, 0.3, 13.0, 0.01, 0.3, kPaperRate}}) {
    const std::vector<TrueMode> truth{{p.f1, p.z1, p.a1, 0.7}, {p.f2, p.z2, p.a2, -2.0}};
    const auto x = decay(truth, p.rate, 2.0, 0.98, noise_for(0.3, 30.0), kLsb, rng);
    for (IdentifyMethod method : kAllIdentifyMethods) {
      IdentifyOptions o;
      o.method = method;
      const IdentifyResult r = identify(x, p.rate, o);
      const std::string what = std::string(to_string(method)) + " " + format_number(p.f1) + "/" +
                               format_number(p.f2) + ": " + r.message;
      const bool model = method == IdentifyMethod::automatic || method == IdentifyMethod::nls ||
                         method == IdentifyMethod::matrix_pencil;
      if (model) {
        ASSERT_TRUE(r.ok()) << what;
        ASSERT_EQ(r.modes.size(), 2u) << what;
      }
      for (const TrueMode& m : truth) {
        const IdentifiedMode* got = near(r, m.frequency_hz);
        if (!got) {
          EXPECT_FALSE(model) << what;
          EXPECT_TRUE(r.message.find("cannot be read apart") != std::string::npos ||
                      r.message.find("gives no mode by its peaks") != std::string::npos)
              << "says why? " << what;
          continue;
        }
        if (model) {
          EXPECT_NEAR(got->frequency_hz, m.frequency_hz, 0.002 * m.frequency_hz) << what;
          EXPECT_NEAR(got->damping_ratio, m.damping_ratio, 0.10 * m.damping_ratio) << what;
        } else {
          // One pair of peaks reads f to ~0.3 % and ζ to 10–30 % at 30 dB (the Monte Carlo
          // study, docs/identification.md): right means within what they report.
          EXPECT_NEAR(got->frequency_hz, m.frequency_hz, 0.02 * m.frequency_hz) << what;
          EXPECT_LT(std::abs(got->frequency_hz - m.frequency_hz), 5.0 * got->frequency_std_hz)
              << what;
          EXPECT_LT(std::abs(got->damping_ratio - m.damping_ratio), 5.0 * got->damping_std) << what;
        }
      }
    }
  }
}

// A decay whose frequency rises 1.3 % and whose damping falls threefold as its amplitude falls
// 80-fold (as the measured beams do): the halves of the record are different modes to a
// constant-mode fit, and the reported spreads, which include each half's drift, make them
// agree within 3 combined standard deviations.
TEST(IdentifyUncertainty, HalvesOfADriftingDecayAgree) {
  std::mt19937_64 rng(test::seed() + 13);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double rate = 2048.0;
  std::vector<double> t, x;
  double a = 1.0, phase = 0.3;
  for (int i = 0; i < 20 * 2048; ++i) {
    const double progress = std::clamp(std::log(a) / std::log(1.0 / 80.0), 0.0, 1.0);
    const double f = 7.85 * (1.0 + 0.013 * progress), z = 0.009 * (1.0 - 2.0 / 3.0 * progress);
    t.push_back(i / rate);
    x.push_back(0.45 + a * std::cos(phase) + 0.01 * gauss(rng));
    phase += 2.0 * kPi * f / rate;
    a *= std::exp(-z * 2.0 * kPi * f / rate);
  }
  IdentifyOptions first, second;
  first.end_s = 10.0;
  second.start_s = 10.0;
  const IdentifyResult r1 = identify(t, x, first), r2 = identify(t, x, second);
  ASSERT_TRUE(r1.ok() && r2.ok()) << r1.message << " / " << r2.message;
  const IdentifiedMode &m1 = *r1.dominant(), &m2 = *r2.dominant();
  EXPECT_GT(m2.frequency_hz - m1.frequency_hz, 0.03);  // the drift is real
  EXPECT_LT(std::abs(m1.frequency_hz - m2.frequency_hz),
            3.0 * std::hypot(m1.frequency_std_hz, m2.frequency_std_hz))
      << m1.to_string() << " / " << m2.to_string();
  EXPECT_LT(std::abs(m1.damping_ratio - m2.damping_ratio),
            3.0 * std::hypot(m1.damping_std, m2.damping_std))
      << m1.to_string() << " / " << m2.to_string();
}

// The paper's peak methods (and nls) on the measured beams without a hand-given band: the
// first bending mode (the dominant one by displacement; the 50 and 140 Hz modes carry more
// acceleration), and the halves of a record agreeing within 3 combined standard deviations
// (`auto`, channel 2; docs/identification.md has every method and channel).
TEST(IdentifyMeasured, PeakMethodsWithoutABandAndHalvesThatAgree) {
  const std::filesystem::path dir = measured_dir();
  SETTLE_NEED_MEASURED_DATA(dir);
  for (const Beam& beam : {Beam{"cantilever_steel_2048hz.csv", 7.80, 7.90},
                           Beam{"cantilever_aluminium_2048hz.csv", 6.80, 6.90}}) {
    const CsvTable table = read_csv(dir / beam.file);
    const std::vector<double> time = table.column("time_s");
    for (const char* ch : {"acc_1", "acc_2"}) {
      const std::vector<double> x = table.column(ch);
      for (IdentifyMethod method :
           {IdentifyMethod::two_peak, IdentifyMethod::log_decrement, IdentifyMethod::nls}) {
        IdentifyOptions o;
        o.method = method;
        const IdentifyResult r = identify(time, x, o);
        ASSERT_TRUE(r.ok()) << beam.file << " " << ch << " " << to_string(method) << ": "
                            << r.message;
        const IdentifiedMode* d = r.dominant();
        ASSERT_NE(d, nullptr);
        EXPECT_GT(d->frequency_hz, beam.f_lo) << beam.file << " " << ch << " " << to_string(method);
        EXPECT_LT(d->frequency_hz, beam.f_hi) << beam.file << " " << ch << " " << to_string(method);
        EXPECT_EQ(&r.modes.front(), d) << "the first bending mode is the lowest listed";
      }
      if (std::string(ch) == "acc_1") continue;  // the halves on one channel keep this fast
      IdentifyOptions first, second;
      first.end_s = 10.0;
      second.start_s = 10.0;
      const IdentifyResult r1 = identify(time, x, first), r2 = identify(time, x, second);
      ASSERT_TRUE(r1.ok() && r2.ok());
      const IdentifiedMode &m1 = *r1.dominant(), &m2 = *r2.dominant();
      EXPECT_LT(std::abs(m1.frequency_hz - m2.frequency_hz),
                3.0 * std::hypot(m1.frequency_std_hz, m2.frequency_std_hz))
          << beam.file << " " << ch << ": " << m1.to_string() << " / " << m2.to_string();
      EXPECT_LT(std::abs(m1.damping_ratio - m2.damping_ratio),
                3.0 * std::hypot(m1.damping_std, m2.damping_std))
          << beam.file << " " << ch << ": " << m1.to_string() << " / " << m2.to_string();
    }
  }
}
