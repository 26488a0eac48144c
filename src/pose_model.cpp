#include "settle/pose_model.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "settle/error.hpp"

namespace settle {

namespace {

using Eigen::Index;

constexpr std::array<std::string_view, kPoseInputCount> kInputNames{
    "q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad", "q6_rad", "payload_kg"};
constexpr std::array<std::string_view, kPoseInputCount> kShortNames{"q1", "q2", "q3",     "q4",
                                                                    "q5", "q6", "payload"};

// The inputs a term multiplies: none (constant), one (linear) or two (square or cross).
struct TermInputs {
  int count = 0;
  std::size_t first = 0;
  std::size_t second = 0;
};

constexpr std::array<TermInputs, kQuadraticTermCount> make_term_inputs() {
  std::array<TermInputs, kQuadraticTermCount> terms{};
  std::size_t t = 1;
  for (std::size_t j = 0; j < kPoseInputCount; ++j) terms[t++] = {1, j, j};
  for (std::size_t k = 0; k < kPoseInputCount; ++k) {
    for (std::size_t l = k; l < kPoseInputCount; ++l) terms[t++] = {2, k, l};
  }
  return terms;
}
constexpr std::array<TermInputs, kQuadraticTermCount> kTermInputs = make_term_inputs();

std::string join(const auto& values, auto&& format) {
  std::string s = "{";
  bool first = true;
  for (const auto& v : values) {
    s += (first ? "" : ", ") + format(v);
    first = false;
  }
  return s + "}";
}

std::string numbers(const auto& values) {
  return join(values, [](double v) { return format_number(v); });
}

std::string boolean(bool b) {
  return b ? "true" : "false";
}

std::string transform_name(TargetTransform t) {
  switch (t) {
    case TargetTransform::identity:
      return "TargetTransform::identity";
    case TargetTransform::log:
      return "TargetTransform::log";
    case TargetTransform::inverse_square:
      return "TargetTransform::inverse_square";
  }
  return "?";
}

// z = g(y) and its derivative; the caller has checked y is in the domain.
double forward(TargetTransform t, double y) {
  switch (t) {
    case TargetTransform::identity:
      return y;
    case TargetTransform::log:
      return std::log(y);
    case TargetTransform::inverse_square:
      return 1.0 / (y * y);
  }
  return y;
}

double forward_slope(TargetTransform t, double y) {
  switch (t) {
    case TargetTransform::identity:
      return 1.0;
    case TargetTransform::log:
      return 1.0 / y;
    case TargetTransform::inverse_square:
      return -2.0 / (y * y * y);
  }
  return 1.0;
}

// y = g⁻¹(z) with the std mapped by the delta method, or nothing when z has no preimage.
struct BackTransformed {
  double value = 0.0;
  double std = 0.0;
  bool defined = false;
};

BackTransformed backward(TargetTransform t, double z, double z_std) {
  switch (t) {
    case TargetTransform::identity:
      return {z, z_std, true};
    case TargetTransform::log: {
      const double y = std::exp(z);
      return {y, y * z_std, std::isfinite(y)};
    }
    case TargetTransform::inverse_square: {
      if (!(z > 0.0)) return {};
      const double y = 1.0 / std::sqrt(z);
      return {y, 0.5 * y * y * y * z_std, std::isfinite(y)};
    }
  }
  return {};
}

// SplitMix64 (Steele, Lea & Flood 2014): fully specified, so the fold assignment of a seed is
// the same with every standard library (std::shuffle's algorithm is not specified).
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, bound) without modulo bias: reject the first 2^64 mod bound values.
  std::uint64_t below(std::uint64_t bound) {
    const std::uint64_t threshold = (0 - bound) % bound;
    std::uint64_t r = next();
    while (r < threshold) r = next();
    return r % bound;
  }
};

void check_finite_pose(const JointPose& pose_rad, double payload_kg, std::string_view what) {
  for (std::size_t j = 0; j < kPoseJointCount; ++j) {
    if (!std::isfinite(pose_rad[j])) {
      throw InvalidArgument(std::string(what) + ": joint " + std::to_string(j + 1) + " angle " +
                            format_number(pose_rad[j]) + " rad must be finite");
    }
  }
  if (!std::isfinite(payload_kg) || payload_kg < 0.0) {
    throw InvalidArgument(std::string(what) + ": payload " + format_number(payload_kg) +
                          " kg must be finite and >= 0");
  }
}

PoseInputs inputs_of(const JointPose& pose_rad, double payload_kg) {
  PoseInputs x{};
  std::copy(pose_rad.begin(), pose_rad.end(), x.begin());
  x[kPoseJointCount] = payload_kg;
  return x;
}

// The fit of one output over the kept columns of the standardised design.
QuadraticOutputFit fit_output(const Eigen::MatrixXd& design, const std::vector<std::size_t>& kept,
                              const std::vector<const CalibrationSample*>& rows,
                              const std::vector<std::size_t>& row_index, PoseOutput output,
                              TargetTransform transform, bool weighted, double tolerance) {
  const auto n = static_cast<Index>(rows.size());
  const auto r = static_cast<Index>(kept.size());
  const char* what = output == PoseOutput::frequency ? "frequency" : "damping ratio";
  Eigen::VectorXd z(n);
  Eigen::VectorXd z_std(n);
  for (Index i = 0; i < n; ++i) {
    const CalibrationSample& s = *rows[static_cast<std::size_t>(i)];
    const double y = output == PoseOutput::frequency ? s.frequency_hz : s.damping_ratio;
    const double y_std = output == PoseOutput::frequency ? s.frequency_std_hz : s.damping_std;
    if (transform != TargetTransform::identity && !(y > 0.0)) {
      throw InvalidArgument("sample " + std::to_string(row_index[static_cast<std::size_t>(i)]) +
                            ": " + what + " " + format_number(y) + " cannot be fitted in the " +
                            std::string(settle::to_string(transform)) +
                            " space, which needs values > 0");
    }
    z[i] = forward(transform, y);
    z_std[i] = std::abs(forward_slope(transform, y)) * y_std;
  }
  Eigen::VectorXd sqrt_w = Eigen::VectorXd::Ones(n);
  if (weighted) {
    std::vector<double> stds(z_std.data(), z_std.data() + n);
    const double median_std = percentile(stds, 0.5);
    if (!(median_std > 0.0)) {
      throw InvalidArgument(std::string("weighted fit: the ") + what +
                            " std of every identified sample is 0; fit unweighted or supply "
                            "the identification's std");
    }
    // A std far below the others (a lucky decay, a noise-free twin stop) would otherwise
    // take over the fit: floor it at 1 % of the median.
    const double floor_std = 0.01 * median_std;
    Eigen::VectorXd w(n);
    for (Index i = 0; i < n; ++i) {
      const double s = std::max(z_std[i], floor_std);
      w[i] = 1.0 / (s * s);
    }
    w /= w.mean();  // unit mean weight: σ² is then the variance of a typical sample
    sqrt_w = w.cwiseSqrt();
  }
  Eigen::MatrixXd a(n, r);
  for (Index c = 0; c < r; ++c) {
    a.col(c) =
        design.col(static_cast<Index>(kept[static_cast<std::size_t>(c)])).cwiseProduct(sqrt_w);
  }
  const Eigen::VectorXd b = z.cwiseProduct(sqrt_w);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(n, r);
  qr.setThreshold(tolerance);
  qr.compute(a);
  if (qr.rank() < r) {
    throw NoResult(std::string("the weighted design of the ") + what + " has rank " +
                   std::to_string(qr.rank()) + " < " + std::to_string(r) +
                   " identifiable terms: the weights differ too much; fit unweighted");
  }
  const Eigen::VectorXd c = qr.solve(b);
  QuadraticOutputFit fit;
  fit.transform = transform;
  fit.weighted = weighted;
  for (Index k = 0; k < r; ++k) fit.coefficients[kept[static_cast<std::size_t>(k)]] = c[k];
  fit.residual_dof = rows.size() - kept.size();
  fit.residual_variance = (a * c - b).squaredNorm() / static_cast<double>(fit.residual_dof);
  // (AᵀA)⁻¹ = P (RᵀR)⁻¹ Pᵀ from A P = Q R.
  const Eigen::MatrixXd rr = qr.matrixR().topLeftCorner(r, r).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd r_inv =
      rr.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(r, r));
  const Eigen::MatrixXd gram_inv =
      qr.colsPermutation() * (r_inv * r_inv.transpose()) * qr.colsPermutation().transpose();
  fit.inverse_gram.resize(static_cast<std::size_t>(r * r));
  for (Index i = 0; i < r; ++i) {
    for (Index j = 0; j < r; ++j) {
      // Symmetrise: the product is symmetric up to rounding.
      fit.inverse_gram[static_cast<std::size_t>(i * r + j)] =
          0.5 * (gram_inv(i, j) + gram_inv(j, i));
    }
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(rr);
  const auto& sv = svd.singularValues();
  fit.condition_number =
      sv[r - 1] > 0.0 ? sv[0] / sv[r - 1] : std::numeric_limits<double>::infinity();
  return fit;
}

}  // namespace

const std::array<std::string_view, kPoseInputCount>& pose_input_names() {
  return kInputNames;
}

std::string_view to_string(SampleStatus status) {
  return status == SampleStatus::identified ? "identified" : "failed";
}

PoseInputs CalibrationSample::inputs() const {
  return inputs_of(pose_rad, payload_kg);
}

std::string CalibrationSample::to_string() const {
  return "CalibrationSample{" + numbers(pose_rad) + ", " + format_number(payload_kg) + ", " +
         format_number(frequency_hz) + ", " + format_number(damping_ratio) + ", " +
         format_number(frequency_std_hz) + ", " + format_number(damping_std) + ", " +
         format_number(quality) + ", SampleStatus::" + std::string(settle::to_string(status)) + "}";
}

std::optional<std::string> sample_problem(const CalibrationSample& s) {
  for (std::size_t j = 0; j < kPoseJointCount; ++j) {
    // 100 rad is 16 turns: beyond any joint's travel, and far enough from overflow that the
    // fit's standardised features stay finite.
    if (!std::isfinite(s.pose_rad[j]) || std::abs(s.pose_rad[j]) > 100.0) {
      return "joint " + std::to_string(j + 1) + " angle " + format_number(s.pose_rad[j]) +
             " rad must be finite and within ±100 rad";
    }
  }
  if (!std::isfinite(s.payload_kg) || s.payload_kg < 0.0 || s.payload_kg > 1e4) {
    return "payload " + format_number(s.payload_kg) + " kg must be in [0, 1e4]";
  }
  const std::array<std::pair<const char*, double>, 5> fields{{{"frequency", s.frequency_hz},
                                                              {"damping ratio", s.damping_ratio},
                                                              {"frequency std", s.frequency_std_hz},
                                                              {"damping std", s.damping_std},
                                                              {"quality", s.quality}}};
  for (const auto& [name, value] : fields) {
    if (!std::isfinite(value))
      return std::string(name) + " " + format_number(value) + " must be finite";
  }
  if (s.status == SampleStatus::failed) return std::nullopt;
  if (s.frequency_hz <= 0.0 || s.frequency_hz > 1e6) {
    return "frequency " + format_number(s.frequency_hz) +
           " Hz of an identified sample must be in (0, 1e6]";
  }
  if (s.damping_ratio < 0.0 || s.damping_ratio >= 1.0) {
    return "damping ratio " + format_number(s.damping_ratio) + " must be in [0, 1)";
  }
  if (s.frequency_std_hz < 0.0) {
    return "frequency std " + format_number(s.frequency_std_hz) + " Hz must be >= 0";
  }
  if (s.damping_std < 0.0) return "damping std " + format_number(s.damping_std) + " must be >= 0";
  return std::nullopt;
}

std::size_t CalibrationDataset::identified_count() const {
  return static_cast<std::size_t>(std::count_if(
      samples.begin(), samples.end(),
      [](const CalibrationSample& s) { return s.status == SampleStatus::identified; }));
}

std::size_t CalibrationDataset::failed_count() const {
  return samples.size() - identified_count();
}

void CalibrationDataset::validate() const {
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (auto problem = sample_problem(samples[i])) {
      throw InvalidArgument("sample " + std::to_string(i) + ": " + *problem);
    }
  }
}

std::string CalibrationDataset::to_string() const {
  return "CalibrationDataset{" +
         join(samples, [](const CalibrationSample& s) { return s.to_string(); }) + ", " +
         (servo ? servo->to_string() : std::string("std::nullopt")) + "}";
}

std::string InputRange::to_string() const {
  return "InputRange{" + format_number(min) + ", " + format_number(max) + ", " + boolean(varied) +
         "}";
}

TrainingRange TrainingRange::of(const CalibrationDataset& dataset, double min_joint_range_rad,
                                double min_payload_range_kg) {
  TrainingRange range;
  constexpr double inf = std::numeric_limits<double>::infinity();
  for (auto& in : range.inputs) in = {inf, -inf, false};
  range.frequency_hz = {inf, -inf, false};
  range.damping_ratio = {inf, -inf, false};
  auto widen = [](InputRange& r, double v) {
    r.min = std::min(r.min, v);
    r.max = std::max(r.max, v);
  };
  for (const CalibrationSample& s : dataset.samples) {
    if (s.status != SampleStatus::identified) {
      ++range.failed_samples;
      continue;
    }
    ++range.samples;
    const PoseInputs x = s.inputs();
    for (std::size_t j = 0; j < kPoseInputCount; ++j) widen(range.inputs[j], x[j]);
    widen(range.frequency_hz, s.frequency_hz);
    widen(range.damping_ratio, s.damping_ratio);
  }
  if (range.samples == 0) {
    for (auto& in : range.inputs) in = {};
    range.frequency_hz = {};
    range.damping_ratio = {};
    return range;
  }
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const double minimum = j < kPoseJointCount ? min_joint_range_rad : min_payload_range_kg;
    InputRange& in = range.inputs[j];
    in.varied = in.max - in.min >= minimum && in.max > in.min;
  }
  range.frequency_hz.varied = range.frequency_hz.max > range.frequency_hz.min;
  range.damping_ratio.varied = range.damping_ratio.max > range.damping_ratio.min;
  return range;
}

bool TrainingRange::contains(const PoseInputs& x) const {
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const InputRange& in = inputs[j];
    if (!in.varied) continue;
    const double slack = 1e-9 * (in.max - in.min);
    if (x[j] < in.min - slack || x[j] > in.max + slack) return false;
  }
  return true;
}

std::string TrainingRange::to_string() const {
  return "TrainingRange{" + join(inputs, [](const InputRange& r) { return r.to_string(); }) + ", " +
         frequency_hz.to_string() + ", " + damping_ratio.to_string() + ", " +
         std::to_string(samples) + ", " + std::to_string(failed_samples) + "}";
}

std::string ModePrediction::to_string() const {
  return "ModePrediction{" + format_number(frequency_hz) + ", " + format_number(damping_ratio) +
         ", " + format_number(frequency_std_hz) + ", " + format_number(damping_std) + ", " +
         boolean(extrapolated) + ", " + boolean(clamped) + "}";
}

std::string_view to_string(TargetTransform transform) {
  switch (transform) {
    case TargetTransform::identity:
      return "identity";
    case TargetTransform::log:
      return "log";
    case TargetTransform::inverse_square:
      return "inverse-square";
  }
  return "?";
}

TargetTransform parse_target_transform(std::string_view name) {
  for (TargetTransform t :
       {TargetTransform::identity, TargetTransform::log, TargetTransform::inverse_square}) {
    if (name == to_string(t)) return t;
  }
  throw InvalidArgument("unknown target transform '" + std::string(name) +
                        "' (known: identity, log, inverse-square)");
}

std::array<double, kQuadraticTermCount> quadratic_features(const PoseInputs& x) {
  std::array<double, kQuadraticTermCount> f{};
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    const TermInputs& in = kTermInputs[t];
    f[t] = in.count == 0 ? 1.0 : in.count == 1 ? x[in.first] : x[in.first] * x[in.second];
  }
  return f;
}

const std::array<std::string, kQuadraticTermCount>& quadratic_term_names() {
  static const std::array<std::string, kQuadraticTermCount> names = [] {
    std::array<std::string, kQuadraticTermCount> n;
    for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
      const TermInputs& in = kTermInputs[t];
      const std::string a(kShortNames[in.first]);
      const std::string b(kShortNames[in.second]);
      n[t] = in.count == 0           ? "1"
             : in.count == 1         ? a
             : in.first == in.second ? a + "^2"
                                     : a + "*" + b;
    }
    return n;
  }();
  return names;
}

QuadraticFitOptions QuadraticFitOptions::paper() {
  QuadraticFitOptions o;
  o.frequency_transform = TargetTransform::identity;
  o.damping_transform = TargetTransform::identity;
  o.weighted = false;
  return o;
}

void QuadraticFitOptions::validate() const {
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    throw InvalidArgument("rank tolerance " + format_number(rank_tolerance) +
                          " of the quadratic fit must be in (0, 1)");
  }
  if (!(min_joint_range_rad >= 0.0) || !std::isfinite(min_joint_range_rad)) {
    throw InvalidArgument("minimum joint range " + format_number(min_joint_range_rad) +
                          " rad of the quadratic fit must be finite and >= 0");
  }
  if (!(min_payload_range_kg >= 0.0) || !std::isfinite(min_payload_range_kg)) {
    throw InvalidArgument("minimum payload range " + format_number(min_payload_range_kg) +
                          " kg of the quadratic fit must be finite and >= 0");
  }
}

std::string QuadraticFitOptions::to_string() const {
  return "QuadraticFitOptions{" + transform_name(frequency_transform) + ", " +
         transform_name(damping_transform) + ", " + boolean(weighted) + ", " +
         format_number(rank_tolerance) + ", " + format_number(min_joint_range_rad) + ", " +
         format_number(min_payload_range_kg) + "}";
}

std::string QuadraticOutputFit::to_string() const {
  return "QuadraticOutputFit{" + transform_name(transform) + ", " + boolean(weighted) + ", " +
         numbers(coefficients) + ", " + numbers(inverse_gram) + ", " +
         format_number(residual_variance) + ", " + std::to_string(residual_dof) + ", " +
         format_number(condition_number) + "}";
}

std::unique_ptr<PoseModel> QuadraticPoseModel::clone() const {
  return std::make_unique<QuadraticPoseModel>(*this);
}

std::size_t QuadraticPoseModel::rank() const {
  return static_cast<std::size_t>(std::count(identifiable.begin(), identifiable.end(), true));
}

std::vector<std::string> QuadraticPoseModel::unidentifiable_terms() const {
  std::vector<std::string> names;
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    if (!identifiable[t]) names.push_back(quadratic_term_names()[t]);
  }
  return names;
}

PoseInputs QuadraticPoseModel::standardise(const PoseInputs& x) const {
  PoseInputs u{};
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    u[j] = training.inputs[j].varied ? (x[j] - center[j]) / scale[j] : 0.0;
  }
  return u;
}

double QuadraticPoseModel::transformed_value(PoseOutput output, const PoseInputs& x) const {
  const QuadraticOutputFit& fit = output == PoseOutput::frequency ? frequency : damping;
  const auto phi = quadratic_features(standardise(x));
  double z = 0.0;
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) z += fit.coefficients[t] * phi[t];
  return z;
}

double QuadraticPoseModel::leverage(PoseOutput output, const PoseInputs& x) const {
  const QuadraticOutputFit& fit = output == PoseOutput::frequency ? frequency : damping;
  const auto phi = quadratic_features(standardise(x));
  std::array<double, kQuadraticTermCount> kept{};
  std::size_t r = 0;
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    if (identifiable[t]) kept[r++] = phi[t];
  }
  double h = 0.0;
  for (std::size_t i = 0; i < r; ++i) {
    double row = 0.0;
    for (std::size_t j = 0; j < r; ++j) row += fit.inverse_gram[i * r + j] * kept[j];
    h += kept[i] * row;
  }
  return std::max(h, 0.0);  // a quadratic form of a positive-definite matrix, up to rounding
}

ModePrediction QuadraticPoseModel::predict(const JointPose& pose_rad, double payload_kg) const {
  check_finite_pose(pose_rad, payload_kg, "quadratic pose model");
  const PoseInputs x = inputs_of(pose_rad, payload_kg);
  const PoseInputs u = standardise(x);
  // Distance outside the training box in half-widths, over the inputs that varied.
  double d = 0.0;
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    if (training.inputs[j].varied) d = std::max(d, std::abs(u[j]) - 1.0);
  }
  ModePrediction p;
  p.extrapolated = !training.contains(x);
  if (!p.extrapolated) d = 0.0;  // inside the slack of the boundary
  const double widen = std::pow(1.0 + d, 6);
  auto one = [&](PoseOutput output, const InputRange& spread, double& value, double& std_out) {
    const QuadraticOutputFit& fit = output == PoseOutput::frequency ? frequency : damping;
    const double z = transformed_value(output, x);
    const double z_std = std::sqrt(fit.residual_variance * (widen + leverage(output, x)));
    const BackTransformed y = backward(fit.transform, z, z_std);
    const bool physical = y.defined && y.value > 0.0 &&
                          (output == PoseOutput::frequency || y.value < 1.0) &&
                          std::isfinite(y.std);
    if (physical || (output == PoseOutput::damping && y.defined && y.value == 0.0)) {
      value = y.value;
      std_out = y.std;
      return;
    }
    // No physical preimage: fall back to the training extreme the raw value ran past (an
    // inverse square ≤ 0 or an overflowing exponential ran past +∞), with a std covering
    // the whole training spread, so a robust design still sees a band.
    const bool ran_high = !y.defined || y.value >= 1.0;
    value = ran_high ? spread.max : spread.min;
    std_out = std::max(y.defined && std::isfinite(y.std) ? y.std : 0.0, spread.max - spread.min);
    p.clamped = true;
  };
  one(PoseOutput::frequency, training.frequency_hz, p.frequency_hz, p.frequency_std_hz);
  one(PoseOutput::damping, training.damping_ratio, p.damping_ratio, p.damping_std);
  return p;
}

std::array<double, kQuadraticTermCount> QuadraticPoseModel::raw_coefficients(
    PoseOutput output) const {
  const QuadraticOutputFit& fit = output == PoseOutput::frequency ? frequency : damping;
  // u_j = a_j x_j + b_j; expand every product of the standardised polynomial.
  PoseInputs a{};
  PoseInputs b{};
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    if (!training.inputs[j].varied) continue;  // u_j ≡ 0
    a[j] = 1.0 / scale[j];
    b[j] = -center[j] / scale[j];
  }
  std::array<double, kQuadraticTermCount> raw{};
  auto linear = [](std::size_t j) { return 1 + j; };
  auto pair = [](std::size_t k, std::size_t l) {
    // Row-major upper triangle after the 8 constant and linear terms.
    return 1 + kPoseInputCount + k * kPoseInputCount - k * (k - 1) / 2 + (l - k);
  };
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    const double c = fit.coefficients[t];
    const TermInputs& in = kTermInputs[t];
    if (in.count == 0) {
      raw[0] += c;
    } else if (in.count == 1) {
      raw[linear(in.first)] += c * a[in.first];
      raw[0] += c * b[in.first];
    } else {
      const std::size_t k = in.first;
      const std::size_t l = in.second;
      raw[pair(k, l)] += c * a[k] * a[l];
      raw[linear(k)] += c * a[k] * b[l];
      raw[linear(l)] += c * b[k] * a[l];
      raw[0] += c * b[k] * b[l];
    }
  }
  return raw;
}

void QuadraticPoseModel::validate() const {
  auto bad = [](const std::string& what) {
    throw InvalidArgument("quadratic pose model: " + what);
  };
  if (training.samples == 0) bad("it was trained on 0 samples");
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const InputRange& in = training.inputs[j];
    const std::string name(kInputNames[j]);
    if (!std::isfinite(in.min) || !std::isfinite(in.max) || in.min > in.max) {
      bad("training range of " + name + " [" + format_number(in.min) + ", " +
          format_number(in.max) + "] must be finite with min <= max");
    }
    if (!std::isfinite(center[j])) bad("centre of " + name + " must be finite");
    if (!std::isfinite(scale[j]) || scale[j] <= 0.0) {
      bad("scale " + format_number(scale[j]) + " of " + name + " must be finite and > 0");
    }
  }
  for (const InputRange* out : {&training.frequency_hz, &training.damping_ratio}) {
    if (!std::isfinite(out->min) || !std::isfinite(out->max) || out->min > out->max) {
      bad("training output range [" + format_number(out->min) + ", " + format_number(out->max) +
          "] must be finite with min <= max");
    }
  }
  if (!(rank_tolerance > 0.0 && rank_tolerance < 1.0)) {
    bad("rank tolerance " + format_number(rank_tolerance) + " must be in (0, 1)");
  }
  const std::size_t r = rank();
  if (r == 0) bad("no identifiable term");
  for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
    const TermInputs& in = kTermInputs[t];
    const bool fixed_input = (in.count >= 1 && !training.inputs[in.first].varied) ||
                             (in.count == 2 && !training.inputs[in.second].varied);
    if (identifiable[t] && fixed_input) {
      bad("term " + quadratic_term_names()[t] +
          " is marked identifiable but involves an input that did not vary");
    }
  }
  for (const auto* fit : {&frequency, &damping}) {
    const std::string which = fit == &frequency ? "frequency" : "damping";
    for (std::size_t t = 0; t < kQuadraticTermCount; ++t) {
      if (!std::isfinite(fit->coefficients[t])) {
        bad(which + " coefficient of " + quadratic_term_names()[t] + " must be finite");
      }
      if (!identifiable[t] && fit->coefficients[t] != 0.0) {
        bad(which + " coefficient of the unidentifiable term " + quadratic_term_names()[t] +
            " must be 0");
      }
    }
    if (fit->inverse_gram.size() != r * r) {
      bad(which + " inverse Gram matrix has " + std::to_string(fit->inverse_gram.size()) +
          " entries, expected " + std::to_string(r * r) + " (rank " + std::to_string(r) + ")");
    }
    for (double g : fit->inverse_gram) {
      if (!std::isfinite(g)) bad(which + " inverse Gram matrix must be finite");
    }
    if (!std::isfinite(fit->residual_variance) || fit->residual_variance < 0.0) {
      bad(which + " residual variance " + format_number(fit->residual_variance) +
          " must be finite and >= 0");
    }
    if (fit->residual_dof == 0) bad(which + " residual degrees of freedom must be >= 1");
    if (!(fit->condition_number >= 1.0)) {
      bad(which + " condition number " + format_number(fit->condition_number) + " must be >= 1");
    }
  }
}

std::string QuadraticPoseModel::to_string() const {
  return "QuadraticPoseModel{" + training.to_string() + ", " + numbers(center) + ", " +
         numbers(scale) + ", " + join(identifiable, [](bool b) { return boolean(b); }) + ", " +
         format_number(rank_tolerance) + ", " + frequency.to_string() + ", " + damping.to_string() +
         "}";
}

bool operator==(const QuadraticPoseModel& a, const QuadraticPoseModel& b) {
  return a.training == b.training && a.center == b.center && a.scale == b.scale &&
         a.identifiable == b.identifiable && a.rank_tolerance == b.rank_tolerance &&
         a.frequency == b.frequency && a.damping == b.damping;
}

QuadraticPoseModel fit_quadratic(const CalibrationDataset& dataset,
                                 const QuadraticFitOptions& options) {
  options.validate();
  dataset.validate();
  std::vector<const CalibrationSample*> rows;
  std::vector<std::size_t> row_index;
  for (std::size_t i = 0; i < dataset.samples.size(); ++i) {
    if (dataset.samples[i].status != SampleStatus::identified) continue;
    rows.push_back(&dataset.samples[i]);
    row_index.push_back(i);
  }
  if (rows.empty()) {
    throw NoResult("no identified samples to fit the quadratic model to (" +
                   std::to_string(dataset.failed_count()) + " failed)");
  }
  QuadraticPoseModel model;
  model.rank_tolerance = options.rank_tolerance;
  model.training =
      TrainingRange::of(dataset, options.min_joint_range_rad, options.min_payload_range_kg);
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const InputRange& in = model.training.inputs[j];
    model.center[j] = 0.5 * (in.min + in.max);
    model.scale[j] = in.varied ? 0.5 * (in.max - in.min) : 1.0;
  }
  const auto n = static_cast<Index>(rows.size());
  const auto p = static_cast<Index>(kQuadraticTermCount);
  Eigen::MatrixXd design(n, p);
  for (Index i = 0; i < n; ++i) {
    const auto phi =
        quadratic_features(model.standardise(rows[static_cast<std::size_t>(i)]->inputs()));
    for (Index t = 0; t < p; ++t) design(i, t) = phi[static_cast<std::size_t>(t)];
  }
  // Rank detection in eq. 15's order: classical Gram–Schmidt with one re-orthogonalisation
  // (orthogonal to working precision), keeping a term only when its column has a part outside
  // the span of the kept terms before it.
  Eigen::MatrixXd basis(n, p);
  std::vector<std::size_t> kept;
  for (Index t = 0; t < p; ++t) {
    Eigen::VectorXd v = design.col(t);
    const double norm = v.norm();
    bool keep = norm > 0.0;
    if (keep) {
      const auto k = static_cast<Index>(kept.size());
      for (int pass = 0; pass < 2 && k > 0; ++pass) {
        v -= basis.leftCols(k) * (basis.leftCols(k).transpose() * v);
      }
      const double residual = v.norm();
      keep = residual > options.rank_tolerance * norm;
      if (keep) basis.col(k) = v / residual;
    }
    model.identifiable[static_cast<std::size_t>(t)] = keep;
    if (keep) kept.push_back(static_cast<std::size_t>(t));
  }
  if (rows.size() <= kept.size()) {
    throw NoResult("too few samples for the quadratic model: " + std::to_string(rows.size()) +
                   " identified samples for " + std::to_string(kept.size()) +
                   " identifiable terms; the fit needs at least " +
                   std::to_string(kept.size() + 1) +
                   " (one residual degree of freedom for the uncertainty)");
  }
  model.frequency =
      fit_output(design, kept, rows, row_index, PoseOutput::frequency, options.frequency_transform,
                 options.weighted, options.rank_tolerance);
  model.damping = fit_output(design, kept, rows, row_index, PoseOutput::damping,
                             options.damping_transform, options.weighted, options.rank_tolerance);
  return model;
}

PoseModelFitter quadratic_fitter(const QuadraticFitOptions& options) {
  options.validate();
  return [options](const CalibrationDataset& dataset) -> std::unique_ptr<PoseModel> {
    return std::make_unique<QuadraticPoseModel>(fit_quadratic(dataset, options));
  };
}

std::string ErrorStatistics::to_string() const {
  return "ErrorStatistics{" + format_number(median) + ", " + format_number(p95) + ", " +
         format_number(mean) + ", " + format_number(max) + ", " + format_number(within_2std) + "}";
}

std::string PredictionErrorSummary::to_string() const {
  return "PredictionErrorSummary{" + std::to_string(samples) + ", " + std::to_string(extrapolated) +
         ", " + frequency.to_string() + ", " + damping.to_string() + "}";
}

PredictionErrorSummary summarise_prediction_errors(std::span<const CalibrationSample> truth,
                                                   std::span<const ModePrediction> predictions) {
  if (truth.size() != predictions.size()) {
    throw InvalidArgument("prediction errors: " + std::to_string(predictions.size()) +
                          " predictions for " + std::to_string(truth.size()) + " samples");
  }
  if (truth.empty()) throw InvalidArgument("prediction errors: no samples to compare");
  PredictionErrorSummary summary;
  summary.samples = truth.size();
  std::vector<double> f_err;
  std::vector<double> z_err;
  std::size_t f_in = 0;
  std::size_t z_in = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const CalibrationSample& s = truth[i];
    if (s.status != SampleStatus::identified) {
      throw InvalidArgument("prediction errors: sample " + std::to_string(i) +
                            " is a failed sample and has no mode to compare with");
    }
    const ModePrediction& p = predictions[i];
    if (p.extrapolated) ++summary.extrapolated;
    const double df = std::abs(p.frequency_hz - s.frequency_hz);
    f_err.push_back(df / s.frequency_hz);
    if (df <= 2.0 * p.frequency_std_hz) ++f_in;
    // A measured damping of exactly 0 has no relative error; it is left out of the damping
    // statistics.
    if (s.damping_ratio > 0.0) {
      const double dz = std::abs(p.damping_ratio - s.damping_ratio);
      z_err.push_back(dz / s.damping_ratio);
      if (dz <= 2.0 * p.damping_std) ++z_in;
    }
  }
  auto stats = [](const std::vector<double>& e, std::size_t within) {
    ErrorStatistics st;
    if (e.empty()) return st;
    st.median = percentile(e, 0.5);
    st.p95 = percentile(e, 0.95);
    double sum = 0.0;
    for (double v : e) sum += v;
    st.mean = sum / static_cast<double>(e.size());
    st.max = *std::max_element(e.begin(), e.end());
    st.within_2std = static_cast<double>(within) / static_cast<double>(e.size());
    return st;
  };
  summary.frequency = stats(f_err, f_in);
  summary.damping = stats(z_err, z_in);
  return summary;
}

PredictionErrorSummary evaluate_pose_model(const PoseModel& model,
                                           const CalibrationDataset& held_out) {
  held_out.validate();
  std::vector<CalibrationSample> truth;
  std::vector<ModePrediction> predictions;
  for (const CalibrationSample& s : held_out.samples) {
    if (s.status != SampleStatus::identified) continue;
    truth.push_back(s);
    predictions.push_back(model.predict(s.pose_rad, s.payload_kg));
  }
  if (truth.empty()) throw NoResult("evaluation: the held-out set has no identified sample");
  return summarise_prediction_errors(truth, predictions);
}

std::string CrossValidationOptions::to_string() const {
  return "CrossValidationOptions{" + std::to_string(folds) + ", " + std::to_string(seed) + "}";
}

std::string CrossValidationSummary::to_string() const {
  return "CrossValidationSummary{" + std::to_string(folds) + ", " + std::to_string(seed) + ", " +
         errors.to_string() + "}";
}

CrossValidationResult cross_validate(const CalibrationDataset& dataset,
                                     const PoseModelFitter& fitter,
                                     const CrossValidationOptions& options) {
  if (options.folds < 2) {
    throw InvalidArgument("cross-validation with " + std::to_string(options.folds) +
                          " folds: need at least 2");
  }
  if (!fitter) throw InvalidArgument("cross-validation: no fitter given");
  dataset.validate();
  CrossValidationResult result;
  for (std::size_t i = 0; i < dataset.samples.size(); ++i) {
    if (dataset.samples[i].status == SampleStatus::identified) result.sample_index.push_back(i);
  }
  const std::size_t n = result.sample_index.size();
  const std::size_t k = options.folds;
  if (n < k) {
    throw NoResult("cross-validation: " + std::to_string(n) + " identified samples for " +
                   std::to_string(k) + " folds");
  }
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  SplitMix64 rng{options.seed};
  for (std::size_t i = n - 1; i > 0; --i) {
    std::swap(order[i], order[static_cast<std::size_t>(rng.below(i + 1))]);
  }
  result.fold.assign(n, 0);
  for (std::size_t position = 0; position < n; ++position)
    result.fold[order[position]] = position % k;
  result.predictions.assign(n, ModePrediction{});
  std::vector<char> held_out(dataset.samples.size(), 0);
  for (std::size_t f = 0; f < k; ++f) {
    std::fill(held_out.begin(), held_out.end(), 0);
    for (std::size_t i = 0; i < n; ++i) {
      if (result.fold[i] == f) held_out[result.sample_index[i]] = 1;
    }
    CalibrationDataset training;
    for (std::size_t i = 0; i < dataset.samples.size(); ++i) {
      if (!held_out[i]) training.samples.push_back(dataset.samples[i]);
    }
    std::unique_ptr<PoseModel> model;
    try {
      model = fitter(training);
    } catch (const NoResult& e) {
      throw NoResult("cross-validation fold " + std::to_string(f + 1) + " of " + std::to_string(k) +
                     ": " + e.what());
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (result.fold[i] != f) continue;
      const CalibrationSample& s = dataset.samples[result.sample_index[i]];
      result.predictions[i] = model->predict(s.pose_rad, s.payload_kg);
    }
  }
  std::vector<CalibrationSample> truth;
  truth.reserve(n);
  for (std::size_t i : result.sample_index) truth.push_back(dataset.samples[i]);
  result.summary.folds = k;
  result.summary.seed = options.seed;
  result.summary.errors = summarise_prediction_errors(truth, result.predictions);
  return result;
}

double percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(values.begin(), values.end());
  // Linear interpolation between order statistics (Hyndman & Fan type 7, numpy's default).
  const double h = std::clamp(fraction, 0.0, 1.0) * static_cast<double>(values.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(h));
  const std::size_t hi = std::min(lo + 1, values.size() - 1);
  return values[lo] + (h - static_cast<double>(lo)) * (values[hi] - values[lo]);
}

}  // namespace settle
