#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>

#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/pose_model.hpp"
#include "synthetic_arm.hpp"
#include "test_support.hpp"

using namespace settle;
using test::message_of;

namespace {

using Coefficients = std::array<double, kQuadraticTermCount>;

// An independent evaluation of eq. 14: α0 + Σ αj θj + Σ_{k≤l} αkl θk θl, walking the terms in
// the paper's order without quadratic_features().
double paper_polynomial(const Coefficients& alpha, const PoseInputs& x) {
  double y = alpha[0];
  std::size_t t = 1;
  for (std::size_t j = 0; j < 7; ++j) y += alpha[t++] * x[j];
  for (std::size_t k = 0; k < 7; ++k) {
    for (std::size_t l = k; l < 7; ++l) y += alpha[t++] * x[k] * x[l];
  }
  return y;
}

CalibrationSample sample_at(const PoseInputs& x, double f, double z, double f_std = 0.0,
                            double z_std = 0.0) {
  CalibrationSample s;
  std::copy(x.begin(), x.begin() + 6, s.pose_rad.begin());
  s.payload_kg = x[6];
  s.frequency_hz = f;
  s.damping_ratio = z;
  s.frequency_std_hz = f_std;
  s.damping_std = z_std;
  s.quality = 1.0;
  return s;
}

PoseInputs random_inputs(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> angle(-3.0, 3.0), payload(0.0, 16.0);
  PoseInputs x{};
  for (std::size_t j = 0; j < 6; ++j) x[j] = angle(rng);
  x[6] = payload(rng);
  return x;
}

// A random quadratic truth that stays positive on the random inputs: a large constant and
// small other coefficients (|Σ| ≤ 0.02·(7·3 + 28·16²) < 150 < 400).
Coefficients random_truth(std::mt19937_64& rng, double constant, double spread) {
  std::uniform_real_distribution<double> u(-spread, spread);
  Coefficients c{};
  for (double& v : c) v = u(rng);
  c[0] = constant;
  return c;
}

// Poses of the paper-like grid (30° steps for speed) as inputs.
std::vector<PoseInputs> grid_inputs(const std::vector<double>& payloads, double q1 = 0.3,
                                    double q6 = 0.0, double step_deg = 30.0) {
  std::vector<PoseInputs> xs;
  for (const auto& [q, m] : test::synthetic_grid(payloads, step_deg, q1, q6)) {
    xs.push_back({q[0], q[1], q[2], q[3], q[4], q[5], m});
  }
  return xs;
}

// A truth without any dependence on axes 1 and 6 (what symmetry gives the real arm).
Coefficients truth_without_axes_1_6(std::mt19937_64& rng) {
  Coefficients c = random_truth(rng, 400.0, 0.02);
  const auto& names = quadratic_term_names();
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    if (names[t].find("q1") != std::string::npos || names[t].find("q6") != std::string::npos) {
      c[t] = 0.0;
    }
  }
  return c;
}

CalibrationDataset dataset_of(const std::vector<PoseInputs>& xs, const Coefficients& f_truth,
                              double damping = 0.01) {
  CalibrationDataset d;
  for (const auto& x : xs) d.samples.push_back(sample_at(x, paper_polynomial(f_truth, x), damping));
  return d;
}

}  // namespace

// ---- the regressor (eq. 15) ----

TEST(QuadraticFeatures, OrderAndNamesFollowEquation15) {
  const PoseInputs x{1, 2, 3, 4, 5, 6, 7};
  const auto f = quadratic_features(x);
  const auto& names = quadratic_term_names();
  EXPECT_EQ(f[0], 1.0);
  EXPECT_EQ(f[7], 7.0);         // payload, the paper's θ7 = m
  EXPECT_EQ(f[8], 1.0);         // θ1²
  EXPECT_EQ(f[9], 2.0);         // θ1θ2
  EXPECT_EQ(f[14], 1.0 * 7.0);  // θ1θ7
  EXPECT_EQ(f[15], 4.0);        // θ2²
  EXPECT_EQ(f[16], 6.0);        // θ2θ3
  EXPECT_EQ(f[35], 49.0);       // θ7²
  EXPECT_EQ(names[0], "1");
  EXPECT_EQ(names[7], "payload");
  EXPECT_EQ(names[9], "q1*q2");
  EXPECT_EQ(names[35], "payload^2");
  // Every name evaluated by itself gives its feature: parse "a", "a^2", "a*b".
  auto value = [&](const std::string& n) {
    auto input = [&](const std::string& s) {
      return s == "payload" ? x[6] : x[std::stoul(s.substr(1)) - 1];
    };
    if (n == "1") return 1.0;
    if (auto p = n.find('*'); p != std::string::npos)
      return input(n.substr(0, p)) * input(n.substr(p + 1));
    if (auto p = n.find('^'); p != std::string::npos)
      return input(n.substr(0, p)) * input(n.substr(0, p));
    return input(n);
  };
  std::set<std::string> unique;
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    EXPECT_EQ(f[t], value(names[t])) << names[t];
    unique.insert(names[t]);
  }
  EXPECT_EQ(unique.size(), kQuadraticTermCount);
  // The regressor dotted with coefficients is the paper's polynomial, evaluated independently.
  std::mt19937_64 rng(test::seed());
  const Coefficients c = random_truth(rng, 1.0, 1.0);
  double dot = 0.0;
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) dot += c[t] * f[t];
  EXPECT_NEAR(dot, paper_polynomial(c, x), 1e-12 * std::abs(dot));
}

TEST(TargetTransform, NamesRoundTrip) {
  for (auto t :
       {TargetTransform::identity, TargetTransform::log, TargetTransform::inverse_square}) {
    EXPECT_EQ(parse_target_transform(to_string(t)), t);
  }
  EXPECT_EQ(message_of([] { parse_target_transform("square"); }),
            "unknown target transform 'square' (known: identity, log, inverse-square)");
}

// ---- fitting ----

TEST(QuadraticFit, RecoversANoiseFreeQuadraticExactly) {
  std::mt19937_64 rng(test::seed());
  const Coefficients f_truth = random_truth(rng, 400.0, 0.02);
  const Coefficients z_truth = random_truth(rng, 0.5, 2e-5);
  CalibrationDataset data;
  for (int i = 0; i < 120; ++i) {
    const PoseInputs x = random_inputs(rng);
    data.samples.push_back(
        sample_at(x, paper_polynomial(f_truth, x), paper_polynomial(z_truth, x)));
  }
  const QuadraticPoseModel m = fit_quadratic(data, QuadraticFitOptions::paper());
  EXPECT_EQ(m.rank(), kQuadraticTermCount);
  EXPECT_TRUE(m.unidentifiable_terms().empty());
  const auto f_raw = m.raw_coefficients(PoseOutput::frequency);
  const auto z_raw = m.raw_coefficients(PoseOutput::damping);
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    EXPECT_NEAR(f_raw[t], f_truth[t], 1e-9) << quadratic_term_names()[t];
    EXPECT_NEAR(z_raw[t], z_truth[t], 1e-9) << quadratic_term_names()[t];
  }
  EXPECT_LT(m.frequency.residual_variance, 1e-20);
  EXPECT_EQ(m.frequency.residual_dof, 120u - 36u);
  EXPECT_GE(m.frequency.condition_number, 1.0);
}

TEST(QuadraticFit, PaperGridReportsExactlyTheTermsOfTheFixedAxes) {
  std::mt19937_64 rng(test::seed());
  const Coefficients truth = truth_without_axes_1_6(rng);
  const CalibrationDataset data = dataset_of(grid_inputs({0, 8, 16}), truth);
  const QuadraticPoseModel m = fit_quadratic(data, QuadraticFitOptions::paper());
  // Axes 1 and 6 never move: every term containing them (8 + 8 − 1 shared = 15) is aliased
  // with a lower-order term or zero; the other 21 (1 + 5 linear + 15 quadratic) are kept.
  const std::vector<std::string> expected{"q1",    "q6",    "q1^2",  "q1*q2",      "q1*q3",
                                          "q1*q4", "q1*q5", "q1*q6", "q1*payload", "q2*q6",
                                          "q3*q6", "q4*q6", "q5*q6", "q6^2",       "q6*payload"};
  EXPECT_EQ(m.unidentifiable_terms(), expected);
  EXPECT_EQ(m.rank(), 21u);
  EXPECT_FALSE(m.training.inputs[0].varied);
  EXPECT_FALSE(m.training.inputs[5].varied);
  // It still predicts the truth off the grid, inside the training box, for any angle of
  // axes 1 and 6.
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 50; ++i) {
    PoseInputs x{};
    for (std::size_t j = 0; j < 7; ++j) {
      const InputRange& r = m.training.inputs[j];
      x[j] = r.varied ? r.min + (r.max - r.min) * unit(rng) : 6 * unit(rng) - 3;
    }
    const ModePrediction p = m.predict({x[0], x[1], x[2], x[3], x[4], x[5]}, x[6]);
    EXPECT_NEAR(p.frequency_hz, paper_polynomial(truth, x), 1e-9 * p.frequency_hz);
    EXPECT_FALSE(p.extrapolated);
    EXPECT_NEAR(p.damping_ratio, 0.01, 1e-12);
  }
}

TEST(QuadraticFit, TwoPayloadLevelsMakeThePayloadSquareUnidentifiable) {
  std::mt19937_64 rng(test::seed());
  const Coefficients truth = truth_without_axes_1_6(rng);
  const QuadraticPoseModel m =
      fit_quadratic(dataset_of(grid_inputs({0, 16}), truth), QuadraticFitOptions::paper());
  const auto names = m.unidentifiable_terms();
  EXPECT_EQ(names.size(), 16u);
  EXPECT_NE(std::find(names.begin(), names.end(), "payload^2"), names.end());
  EXPECT_EQ(std::find(names.begin(), names.end(), "payload"), names.end());
}

TEST(QuadraticFit, EncoderJitterOnAFixedAxisIsNotARegressor) {
  std::mt19937_64 rng(test::seed());
  std::normal_distribution<double> jitter(0.0, 1e-5);  // ~0.0006°, far below 1e-3 rad
  const Coefficients truth = truth_without_axes_1_6(rng);
  auto xs = grid_inputs({0, 8, 16});
  for (auto& x : xs) {
    x[0] += jitter(rng);
    x[5] += jitter(rng);
  }
  const QuadraticPoseModel m = fit_quadratic(dataset_of(xs, truth), QuadraticFitOptions::paper());
  EXPECT_EQ(m.rank(), 21u);
  EXPECT_FALSE(m.training.inputs[0].varied);
  // With the threshold at 0 the jitter becomes a (meaningless) regressor.
  QuadraticFitOptions loose = QuadraticFitOptions::paper();
  loose.min_joint_range_rad = 0.0;
  EXPECT_GT(fit_quadratic(dataset_of(xs, truth), loose).rank(), 21u);
}

TEST(QuadraticFit, TransformedValueMatchesTheRawPaperFormAndPredict) {
  // Regressor vs forward model: the standardised model, its expansion into the paper's raw
  // coefficients evaluated by the independent polynomial, and predict() agree.
  std::mt19937_64 rng(test::seed());
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 8, 16}, 30.0), 0.002, 0.05, 7);
  for (auto options : {QuadraticFitOptions{}, QuadraticFitOptions::paper()}) {
    const QuadraticPoseModel m = fit_quadratic(data, options);
    const auto raw_f = m.raw_coefficients(PoseOutput::frequency);
    const auto raw_z = m.raw_coefficients(PoseOutput::damping);
    for (int i = 0; i < 30; ++i) {
      const auto& s = data.samples[static_cast<std::size_t>(rng() % data.samples.size())];
      const PoseInputs x = s.inputs();
      const double zf = m.transformed_value(PoseOutput::frequency, x);
      const double zz = m.transformed_value(PoseOutput::damping, x);
      EXPECT_NEAR(paper_polynomial(raw_f, x), zf, 1e-9 * std::max(1.0, std::abs(zf)));
      EXPECT_NEAR(paper_polynomial(raw_z, x), zz, 1e-9 * std::max(1.0, std::abs(zz)));
      const ModePrediction p = m.predict(s.pose_rad, s.payload_kg);
      const bool log = options.frequency_transform == TargetTransform::log;
      EXPECT_NEAR(p.frequency_hz, log ? std::exp(zf) : zf, 1e-12 * p.frequency_hz);
      EXPECT_NEAR(p.damping_ratio, log ? std::exp(zz) : zz, 1e-12);
    }
  }
}

TEST(QuadraticFit, LeveragesOfTheTrainingPointsSumToTheRank) {
  // trace of the hat matrix = rank: checks (XᵀWX)⁻¹, the standardisation and the features.
  const auto poses = test::synthetic_grid({0, 8, 16}, 30.0);
  auto data = test::synthetic_dataset(poses, 0.002, 0.05, 3);
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> spread(0.5, 2.0);
  for (auto& s : data.samples) s.frequency_std_hz *= spread(rng);  // unequal weights
  for (bool weighted : {false, true}) {
    QuadraticFitOptions o;
    o.weighted = weighted;
    const QuadraticPoseModel m = fit_quadratic(data, o);
    // The weights the fit uses for ln f: 1/(σ_f/f)², normalised to mean 1 (no std is below
    // the 1 % floor here).
    std::vector<double> w;
    for (const auto& s : data.samples) {
      const double rel = s.frequency_std_hz / s.frequency_hz;
      w.push_back(weighted ? 1.0 / (rel * rel) : 1.0);
    }
    double mean = 0.0;
    for (double v : w) mean += v / static_cast<double>(w.size());
    double trace = 0.0;
    for (std::size_t i = 0; i < data.samples.size(); ++i) {
      trace += w[i] / mean * m.leverage(PoseOutput::frequency, data.samples[i].inputs());
    }
    EXPECT_NEAR(trace, static_cast<double>(m.rank()), 1e-8) << "weighted " << weighted;
  }
}

TEST(QuadraticFit, WeightingByStd) {
  std::mt19937_64 rng(test::seed());
  const Coefficients truth = random_truth(rng, 400.0, 0.02);
  std::normal_distribution<double> normal(0.0, 1.0);
  // Equal stds: the weighted fit is the unweighted one.
  CalibrationDataset equal, mixed;
  for (int i = 0; i < 400; ++i) {
    const PoseInputs x = random_inputs(rng);
    const double f = paper_polynomial(truth, x);
    equal.samples.push_back(sample_at(x, f + 0.5 * normal(rng), 0.01, 0.5, 0.001));
    const double noise = i % 2 ? 0.2 : 4.0;  // half the stops twenty times noisier
    mixed.samples.push_back(sample_at(x, f + noise * normal(rng), 0.01, noise, 0.001));
  }
  QuadraticFitOptions plain = QuadraticFitOptions::paper();
  QuadraticFitOptions weighted = plain;
  weighted.weighted = true;
  const auto a = fit_quadratic(equal, plain).raw_coefficients(PoseOutput::frequency);
  const auto b = fit_quadratic(equal, weighted).raw_coefficients(PoseOutput::frequency);
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    EXPECT_NEAR(a[t], b[t], 1e-9 * std::max(1.0, std::abs(a[t])));
  }
  // Unequal stds: weighting by 1/σ² beats equal weights (Gauss–Markov); the expected gain in
  // error is √(mean σ² · mean 1/σ²) = √(8.02 · 12.5) ≈ 10.
  auto rms_error = [&](const QuadraticFitOptions& o) {
    const QuadraticPoseModel m = fit_quadratic(mixed, o);
    double sum = 0.0;
    for (int i = 0; i < 200; ++i) {
      const PoseInputs x = random_inputs(rng);
      const double e = m.transformed_value(PoseOutput::frequency, x) - paper_polynomial(truth, x);
      sum += e * e;
    }
    return std::sqrt(sum / 200);
  };
  EXPECT_LT(rms_error(weighted), 0.35 * rms_error(plain));
  // One stop with std 0 is floored, not infinitely trusted; all stds 0 is an error.
  mixed.samples[0].frequency_std_hz = 0.0;
  EXPECT_NO_THROW(fit_quadratic(mixed, weighted));
  for (auto& s : mixed.samples) s.frequency_std_hz = 0.0;
  EXPECT_THROW(fit_quadratic(mixed, weighted), InvalidArgument);
}

TEST(QuadraticFit, FailedSamplesAreCountedNotUsed) {
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 16}, 30.0), 0.002, 0.05, 5);
  CalibrationDataset with_failed = data;
  CalibrationSample bad;
  bad.status = SampleStatus::failed;
  bad.pose_rad = {9, 9, 9, 9, 9, 9};  // far outside: must not widen the training range
  with_failed.samples.insert(with_failed.samples.begin() + 3, bad);
  with_failed.samples.push_back(bad);
  const QuadraticPoseModel a = fit_quadratic(data);
  QuadraticPoseModel b = fit_quadratic(with_failed);
  EXPECT_EQ(b.training.failed_samples, 2u);
  EXPECT_EQ(with_failed.failed_count(), 2u);
  b.training.failed_samples = 0;
  EXPECT_EQ(a, b);
}

// ---- prediction: uncertainty, extrapolation, clamping ----

TEST(QuadraticPredict, UncertaintyFollowsTheDocumentedRule) {
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 8, 16}, 30.0), 0.002, 0.05, 9);
  const QuadraticPoseModel m = fit_quadratic(data);  // ln f, ln ζ
  const double sigma2 = m.frequency.residual_variance;
  auto expected_std = [&](const PoseInputs& x, double d) {
    const double f = std::exp(m.transformed_value(PoseOutput::frequency, x));
    return f * std::sqrt(sigma2 * (std::pow(1 + d, 6) + m.leverage(PoseOutput::frequency, x)));
  };
  // Inside: σ²(1 + h), mapped by f = e^z (std_f = f std_z).
  const JointPose inside{0.0, test::deg(45), test::deg(60), test::deg(-60), 0.0, 0.0};
  const ModePrediction p = m.predict(inside, 8.0);
  EXPECT_FALSE(p.extrapolated);
  EXPECT_FALSE(p.clamped);
  EXPECT_NEAR(p.frequency_std_hz, expected_std({0, inside[1], inside[2], inside[3], 0, 0, 8}, 0),
              1e-12);
  // Axis 2 beyond its range by 0.2 half-widths: flagged, variance σ²(1.2⁶ + h).
  const InputRange& q2 = m.training.inputs[1];
  const JointPose outside{0.0, q2.max + 0.1 * (q2.max - q2.min), test::deg(60), test::deg(-60), 0.0,
                          0.0};
  const ModePrediction q = m.predict(outside, 8.0);
  EXPECT_TRUE(q.extrapolated);
  const PoseInputs xo{0, outside[1], outside[2], outside[3], 0, 0, 8};
  EXPECT_NEAR(q.frequency_std_hz, expected_std(xo, 0.2), 1e-9 * q.frequency_std_hz);
  EXPECT_GT(q.frequency_std_hz, 1.2 * expected_std(xo, 0.0));
  // Widening grows with the distance; the payload counts like a joint.
  double last = 0.0;
  for (double payload : {16.0, 20.0, 24.0, 32.0}) {
    const ModePrediction r = m.predict(inside, payload);
    EXPECT_EQ(r.extrapolated, payload > 16.0);
    EXPECT_GT(r.frequency_std_hz, last);
    EXPECT_GT(r.damping_std, 0.0);
    last = r.frequency_std_hz;
  }
  // Axes 1 and 6 did not vary: other angles are neither extrapolation nor different.
  const ModePrediction s = m.predict({2.0, inside[1], inside[2], inside[3], 0.0, -1.0}, 8.0);
  EXPECT_FALSE(s.extrapolated);
  EXPECT_EQ(s.frequency_hz, p.frequency_hz);
}

TEST(QuadraticPredict, NonPhysicalOutputIsClampedToTheTrainingSpread) {
  // f = 10 − 2 q2² (identity transform) turns negative beyond q2 ≈ 2.24 rad.
  std::vector<PoseInputs> xs;
  CalibrationDataset d;
  for (double q2 = 0.0; q2 <= 1.5 + 1e-9; q2 += 0.1) {
    for (double m : {0.0, 16.0}) {
      const PoseInputs x{0, q2, 0, 0, 0, 0, m};
      d.samples.push_back(sample_at(x, 10 - 2 * q2 * q2, 0.01 + 0.001 * q2));
    }
  }
  const QuadraticPoseModel model = fit_quadratic(d, QuadraticFitOptions::paper());
  const ModePrediction p = model.predict({0, 3.0, 0, 0, 0, 0}, 8.0);
  EXPECT_TRUE(p.extrapolated);
  EXPECT_TRUE(p.clamped);
  EXPECT_EQ(p.frequency_hz, model.training.frequency_hz.min);
  EXPECT_GE(p.frequency_std_hz, model.training.frequency_hz.max - model.training.frequency_hz.min);
  EXPECT_NO_THROW(p.mode().validate());
  EXPECT_FALSE(model.predict({0, 1.0, 0, 0, 0, 0}, 8.0).clamped);
}

// ---- cross-validation ----

TEST(CrossValidation, ErrorsMatchTheNoiseLevel) {
  // A quadratic truth with Gaussian frequency noise σ: out-of-fold |error| has median
  // 0.674 σ √(1 + h) (h ≈ rank/N_train = 36/480), and ≈ 95 % lie within 2 predicted std.
  std::mt19937_64 rng(test::seed());
  const Coefficients truth = random_truth(rng, 400.0, 0.02);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double sigma = 0.8;
  CalibrationDataset d;
  for (int i = 0; i < 600; ++i) {
    const PoseInputs x = random_inputs(rng);
    d.samples.push_back(sample_at(x, paper_polynomial(truth, x) + sigma * normal(rng),
                                  0.02 * (1 + 0.05 * normal(rng)), sigma, 0.001));
  }
  const CrossValidationResult cv =
      cross_validate(d, quadratic_fitter(QuadraticFitOptions::paper()), {5, 11});
  std::vector<double> abs_err;
  for (std::size_t i = 0; i < cv.predictions.size(); ++i) {
    abs_err.push_back(
        std::abs(cv.predictions[i].frequency_hz - d.samples[cv.sample_index[i]].frequency_hz));
  }
  std::nth_element(abs_err.begin(), abs_err.begin() + 300, abs_err.end());
  const double expected = 0.6745 * sigma * std::sqrt(1.0 + 36.0 / 480.0);
  EXPECT_NEAR(abs_err[300], expected, 0.12 * expected);
  EXPECT_GT(cv.summary.errors.frequency.within_2std, 0.92);
  EXPECT_LT(cv.summary.errors.frequency.within_2std, 0.98);
  // Damping noise is 5 % relative: median relative error ≈ 0.674 × 5 %.
  EXPECT_NEAR(cv.summary.errors.damping.median, 0.6745 * 0.05, 0.15 * 0.6745 * 0.05);
  EXPECT_EQ(cv.summary.errors.samples, 600u);
  EXPECT_LE(cv.summary.errors.frequency.median, cv.summary.errors.frequency.p95);
  EXPECT_LE(cv.summary.errors.frequency.p95, cv.summary.errors.frequency.max);
}

TEST(CrossValidation, FoldsPartitionTheSamplesReproducibly) {
  const std::uint64_t seed = test::seed();
  auto data = test::synthetic_dataset(test::synthetic_grid({0, 8, 16}, 30.0), 0.002, 0.05, seed);
  data.samples[4].status = SampleStatus::failed;
  const auto fitter = quadratic_fitter();
  const auto a = cross_validate(data, fitter, {7, seed});
  ASSERT_EQ(a.sample_index.size(), data.samples.size() - 1);
  EXPECT_EQ(std::count(a.sample_index.begin(), a.sample_index.end(), 4u), 0);
  std::vector<std::size_t> sizes(7, 0);
  for (std::size_t f : a.fold) ++sizes[f];
  const auto [lo, hi] = std::minmax_element(sizes.begin(), sizes.end());
  EXPECT_LE(*hi - *lo, 1u);
  EXPECT_EQ(a, cross_validate(data, fitter, {7, seed}));
  EXPECT_NE(a.fold, cross_validate(data, fitter, {7, seed + 1}).fold);
  // Each prediction comes from a model that never saw the sample: refit without its fold.
  CalibrationDataset rest;
  for (std::size_t i = 0; i < a.sample_index.size(); ++i) {
    if (a.fold[i] != 2) rest.samples.push_back(data.samples[a.sample_index[i]]);
  }
  const QuadraticPoseModel m = fit_quadratic(rest);
  for (std::size_t i = 0; i < a.sample_index.size(); ++i) {
    if (a.fold[i] != 2) continue;
    const auto& s = data.samples[a.sample_index[i]];
    EXPECT_NEAR(a.predictions[i].frequency_hz, m.predict(s.pose_rad, s.payload_kg).frequency_hz,
                1e-9);
  }
}

// ---- the physics-like synthetic arm: the documented choice of transform ----

TEST(QuadraticFit, LogFrequencyBeatsThePaperFormOnAPhysicsLikeArm) {
  // bench/pose_model_study.cpp measures this in full (docs/pose_model.md): on the paper-size
  // grid the held-out median error is 1.4 % for ln f against 2.6 % for the paper's plain f.
  const auto grid = test::synthetic_dataset(test::synthetic_grid({0, 8, 16}), 0.002, 0.05, 1);
  const auto held =
      test::synthetic_dataset(test::synthetic_random_poses(500, test::seed(), 16.0), 0, 0, 0);
  const auto ours = evaluate_pose_model(fit_quadratic(grid), held);
  const auto paper = evaluate_pose_model(fit_quadratic(grid, QuadraticFitOptions::paper()), held);
  EXPECT_LT(ours.frequency.median, 0.75 * paper.frequency.median);
  EXPECT_LT(ours.frequency.p95, paper.frequency.p95);
  EXPECT_LT(ours.frequency.median, 0.025);
  EXPECT_GT(ours.frequency.within_2std, 0.85);  // honest uncertainty: truth inside 2σ
}

// ---- randomized properties ----

TEST(QuadraticFit, RandomizedPropertiesOfTheFit) {
  std::mt19937_64 rng(test::seed());
  for (int trial = 0; trial < 20; ++trial) {
    const Coefficients truth = random_truth(rng, 400.0, 0.02);
    std::normal_distribution<double> normal(0.0, 1.0);
    CalibrationDataset d;
    const int n = 40 + static_cast<int>(rng() % 80);
    for (int i = 0; i < n; ++i) {
      const PoseInputs x = random_inputs(rng);
      d.samples.push_back(sample_at(x, paper_polynomial(truth, x) * (1 + 0.01 * normal(rng)),
                                    0.01 * (1 + 0.05 * normal(rng)), 1.0, 5e-4));
    }
    const QuadraticPoseModel m = fit_quadratic(d);
    // Row order does not matter.
    CalibrationDataset shuffled = d;
    std::shuffle(shuffled.samples.begin(), shuffled.samples.end(), rng);
    const QuadraticPoseModel ms = fit_quadratic(shuffled);
    const PoseInputs x = random_inputs(rng);
    const JointPose q{x[0], x[1], x[2], x[3], x[4], x[5]};
    const ModePrediction p = m.predict(q, x[6]);
    const ModePrediction ps = ms.predict(q, x[6]);
    EXPECT_NEAR(p.frequency_hz, ps.frequency_hz, 1e-9 * p.frequency_hz);
    EXPECT_NEAR(p.frequency_std_hz, ps.frequency_std_hz, 1e-8 * p.frequency_std_hz);
    // Predictions are physical and their std positive.
    EXPECT_NO_THROW(p.mode().validate());
    EXPECT_GT(p.frequency_std_hz, 0.0);
    // Leverage of any point is ≥ 0, and of a training point ≤ 1.
    const double h = m.leverage(PoseOutput::frequency, d.samples[0].inputs());
    EXPECT_GE(h, 0.0);
    EXPECT_LE(h, 1.0 + 1e-9);
    EXPECT_NO_THROW(m.validate());
  }
}

// ---- bad input ----

TEST(PoseModelBadInput, FitAndPredictRejectBadValues) {
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 16}, 30.0), 0.002, 0.05, 2);
  CalibrationDataset bad = data;
  bad.samples[5].pose_rad[2] = std::nan("");
  EXPECT_EQ(message_of([&] { fit_quadratic(bad); }),
            "sample 5: joint 3 angle nan rad must be finite and within ±100 rad");
  bad.samples[5].pose_rad[2] = 1e308;  // finite, but the standardised features overflow
  EXPECT_EQ(message_of([&] { fit_quadratic(bad); }),
            "sample 5: joint 3 angle 1e+308 rad must be finite and within ±100 rad");
  bad = data;
  bad.samples[3].frequency_hz = 1e300;
  EXPECT_THROW(fit_quadratic(bad), InvalidArgument);
  bad = data;
  bad.samples[7].damping_ratio = 1.2;
  EXPECT_EQ(message_of([&] { fit_quadratic(bad); }),
            "sample 7: damping ratio 1.2 must be in [0, 1)");
  bad = data;
  bad.samples[1].payload_kg = -1;
  EXPECT_THROW(fit_quadratic(bad), InvalidArgument);
  bad = data;
  bad.samples[2].damping_ratio = 0.0;  // fine for the paper's form, not for ln ζ
  EXPECT_NO_THROW(fit_quadratic(bad, QuadraticFitOptions::paper()));
  EXPECT_NE(message_of([&] {
              fit_quadratic(bad);
            }).find("sample 2: damping ratio 0 cannot be fitted in the log space"),
            std::string::npos);
  QuadraticFitOptions o;
  o.rank_tolerance = 0.0;
  EXPECT_THROW(fit_quadratic(data, o), InvalidArgument);
  o = {};
  o.min_joint_range_rad = -1;
  EXPECT_THROW(quadratic_fitter(o), InvalidArgument);

  const QuadraticPoseModel m = fit_quadratic(data);
  EXPECT_EQ(message_of([&] {
              (void)m.predict({0, 0, std::nan(""), 0, 0, 0}, 1.0);
            }),
            "quadratic pose model: joint 3 angle nan rad must be finite");
  EXPECT_THROW((void)m.predict({0, 0, 0, 0, 0, 0}, -0.5), InvalidArgument);
  EXPECT_THROW((void)m.predict({0, 0, 0, 0, 0, 0}, INFINITY), InvalidArgument);
}

TEST(PoseModelBadInput, TooFewOrNoSamplesIsNoResult) {
  std::mt19937_64 rng(test::seed());
  const Coefficients truth = random_truth(rng, 400.0, 0.02);
  CalibrationDataset d;
  for (int i = 0; i < 36; ++i) {
    const PoseInputs x = random_inputs(rng);
    d.samples.push_back(sample_at(x, paper_polynomial(truth, x), 0.01));
  }
  EXPECT_EQ(
      message_of([&] { fit_quadratic(d); }),
      "too few samples for the quadratic model: 36 identified samples for 36 identifiable "
      "terms; the fit needs at least 37 (one residual degree of freedom for the uncertainty)");
  EXPECT_THROW(fit_quadratic(d), NoResult);
  const PoseInputs x = random_inputs(rng);
  d.samples.push_back(sample_at(x, paper_polynomial(truth, x), 0.01));
  EXPECT_NO_THROW(fit_quadratic(d));
  for (auto& s : d.samples) s.status = SampleStatus::failed;
  EXPECT_EQ(message_of([&] { fit_quadratic(d); }),
            "no identified samples to fit the quadratic model to (37 failed)");
  EXPECT_THROW(fit_quadratic(CalibrationDataset{}), NoResult);
}

TEST(PoseModelBadInput, CrossValidationAndSummaries) {
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 16}, 30.0), 0.002, 0.05, 2);
  EXPECT_EQ(message_of([&] {
              cross_validate(data, quadratic_fitter(), {1, 1});
            }),
            "cross-validation with 1 folds: need at least 2");
  EXPECT_THROW(cross_validate(data, PoseModelFitter{}, {}), InvalidArgument);
  CalibrationDataset small;
  small.samples.assign(data.samples.begin(), data.samples.begin() + 3);
  EXPECT_THROW(cross_validate(small, quadratic_fitter(), {5, 1}), NoResult);
  // A fold whose training part is too small names the fold: 30 random stops (a full-rank
  // design), 15 per training set, at most 15 identifiable terms.
  std::mt19937_64 rng(test::seed());
  CalibrationDataset thirty;
  for (int i = 0; i < 30; ++i) thirty.samples.push_back(sample_at(random_inputs(rng), 10.0, 0.01));
  const std::string msg = message_of([&] { cross_validate(thirty, quadratic_fitter(), {2, 1}); });
  EXPECT_EQ(msg.rfind("cross-validation fold 1 of 2: too few samples", 0), 0u) << msg;
  const std::vector<CalibrationSample> truth(data.samples.begin(), data.samples.begin() + 2);
  const std::vector<ModePrediction> one(1);
  EXPECT_THROW(summarise_prediction_errors(truth, one), InvalidArgument);
  EXPECT_THROW(summarise_prediction_errors({}, {}), InvalidArgument);
  CalibrationDataset failed_only;
  failed_only.samples.push_back(CalibrationSample{});
  failed_only.samples[0].status = SampleStatus::failed;
  EXPECT_THROW(evaluate_pose_model(fit_quadratic(data), failed_only), NoResult);
}

// ---- value types ----

TEST(PoseModelValues, ToStringAndEquality) {
  CalibrationSample s;
  s.pose_rad = {0.5, 1, 0, 0, 0, 0};
  s.payload_kg = 8;
  s.frequency_hz = 9.5;
  s.damping_ratio = 0.01;
  s.status = SampleStatus::failed;
  EXPECT_EQ(s.to_string(),
            "CalibrationSample{{0.5, 1, 0, 0, 0, 0}, 8, 9.5, 0.01, 0, 0, 0, SampleStatus::failed}");
  EXPECT_EQ((ModePrediction{9.5, 0.01, 0.1, 0.001, true, false}).to_string(),
            "ModePrediction{9.5, 0.01, 0.1, 0.001, true, false}");
  EXPECT_EQ(QuadraticFitOptions::paper().to_string(),
            "QuadraticFitOptions{TargetTransform::identity, TargetTransform::identity, false, "
            "1e-08, 0.001, 0.01}");
  EXPECT_EQ((CrossValidationOptions{5, 3}).to_string(), "CrossValidationOptions{5, 3}");
  const auto data = test::synthetic_dataset(test::synthetic_grid({0, 16}, 30.0), 0.002, 0.05, 2);
  const QuadraticPoseModel m = fit_quadratic(data);
  EXPECT_EQ(m, *dynamic_cast<const QuadraticPoseModel*>(m.clone().get()));
  EXPECT_EQ(m.kind(), "quadratic");
  EXPECT_EQ(m.to_string().rfind("QuadraticPoseModel{TrainingRange{{InputRange{", 0), 0u);
}

// ---- io: dataset CSV and model file ----

TEST(PoseModelIo, DatasetRoundTripsAndNamesBadLines) {
  auto data = test::synthetic_dataset(test::synthetic_grid({0, 16}, 45.0), 0.002, 0.05, 2);
  data.samples[1].status = SampleStatus::failed;
  data.samples[1].frequency_hz = 0;
  data.samples[1].damping_ratio = 0;
  const std::string csv = format_calibration_dataset(data);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,damping_ratio,"
            "frequency_std_hz,damping_std,quality,identified");
  EXPECT_EQ(parse_calibration_dataset(csv, "d.csv"), data);
  const auto path = std::filesystem::temp_directory_path() / "settle_test_dataset.csv";
  write_file_atomic(path, csv);
  EXPECT_EQ(read_calibration_dataset(path), data);
  std::filesystem::remove(path);
  EXPECT_THROW(read_calibration_dataset("/nonexistent/d.csv"), IoError);

  const std::string header =
      "# calibration\nq1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz,"
      "damping_ratio,frequency_std_hz,damping_std,quality";
  const std::string good = "0,0.5,0,0,0,0,8,9.5,0.01,0.01,0.001,0.9\n";
  EXPECT_EQ(parse_calibration_dataset(header + "\n" + good, "d.csv").samples.size(), 1u);
  EXPECT_EQ(message_of([&] {
              parse_calibration_dataset(
                  header + "\n" + good + "\n0,0.5,0,0,0,0,8,nan,0.01,0.01,0.001,0.9\n", "d.csv");
            }),
            "d.csv line 5, column 'frequency_hz': 'nan' is not a finite number");
  EXPECT_EQ(message_of([&] {
              parse_calibration_dataset(
                  header + "\n" + good + "# note\n0,0.5,0,0,0,0,8,9.5,1.5,0.01,0.001,0.9\n",
                  "d.csv");
            }),
            "d.csv line 5: damping ratio 1.5 must be in [0, 1)");
  EXPECT_EQ(message_of([&] {
              parse_calibration_dataset(
                  header + ",identified\n0,0.5,0,0,0,0,8,9.5,0.01,0.01,0.001,0.9,2\n", "d.csv");
            }),
            "d.csv line 3, column 'identified': 2 must be 1 (identified) or 0 (failed)");
  const std::string msg = message_of([] {
    parse_calibration_dataset(
        "q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,payload_kg,frequency_hz\n0,0,0,0,0,0,0,1\n",
        "d.csv");
  });
  EXPECT_EQ(
      msg.rfind("d.csv: missing column(s) damping_ratio, frequency_std_hz, damping_std, quality (",
                0),
      0u)
      << msg;
}
