#pragma once
/// \file pose_model.hpp
/// The pose-dependent vibration model: from a rest pose (six joint angles) and a payload to
/// the arm's first mode (frequency, damping) with its uncertainty, fitted to a calibration
/// dataset. The quadratic model is the paper's sec. 2.2 (eqs. 13–22) made robust: the paper's
/// own grid never moves axes 1 and 6, which makes XᵀX of eq. 22 singular (docs/pose_model.md), so
/// the fit is a rank-revealing least-squares solve that reports the unidentifiable terms and still
/// predicts. Other models (the physics grey-box model of settle::robot) implement PoseModel and
/// share the dataset, the cross-validation and the model file. docs/pose_model.md has the
/// rules (rank threshold, uncertainty, extrapolation) with their reasons.

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/servo.hpp"

#include "settle/mode.hpp"

namespace settle {

/// Number of joints the pose model describes (six-axis arms).
inline constexpr std::size_t kPoseJointCount = 6;
/// Number of inputs of a pose model: q1 … q6 [rad] and the payload [kg] (the paper's θ1 … θ7).
inline constexpr std::size_t kPoseInputCount = 7;
/// Number of terms of the quadratic model (eq. 15): 1 constant, 7 linear, 7 square and 21
/// cross terms.
inline constexpr std::size_t kQuadraticTermCount = 36;

/// Six joint angles [rad], joint 1 first.
using JointPose = std::array<double, kPoseJointCount>;
/// The seven inputs of a pose model: q1 … q6 [rad], then the payload [kg].
using PoseInputs = std::array<double, kPoseInputCount>;

/// Names of the inputs, as the dataset CSV spells its columns: "q1_rad" … "q6_rad",
/// "payload_kg".
const std::array<std::string_view, kPoseInputCount>& pose_input_names();

/// Whether a calibration stop gave a mode.
enum class SampleStatus {
  identified,  ///< the stop's free decay was identified; frequency and damping are valid
  failed,      ///< no mode could be identified; the stop is kept so it is reported, not dropped
};

/// "identified" or "failed".
std::string_view to_string(SampleStatus status);

/// One calibration stop: the rest pose and payload, and the mode identified there.
struct CalibrationSample {
  /// Joint angles of the stop [rad].
  JointPose pose_rad{};
  /// Payload on the flange [kg], ≥ 0.
  double payload_kg = 0.0;
  /// Undamped natural frequency of the identified mode [Hz]; > 0 when identified.
  double frequency_hz = 0.0;
  /// Damping ratio of the identified mode, in [0, 1) when identified.
  double damping_ratio = 0.0;
  /// Standard deviation of frequency_hz from the identification [Hz], ≥ 0.
  double frequency_std_hz = 0.0;
  /// Standard deviation of damping_ratio from the identification, ≥ 0.
  double damping_std = 0.0;
  /// The identification's quality score as the identifier reports it (finite; carried
  /// through, not used by the fit).
  double quality = 0.0;
  /// Identified or failed; failed samples carry no mode and are skipped by fits.
  SampleStatus status = SampleStatus::identified;

  /// The model inputs of the stop: q1 … q6, payload.
  [[nodiscard]] PoseInputs inputs() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const CalibrationSample&, const CalibrationSample&) = default;
};

/// What is wrong with a sample, or nothing: non-finite values, an angle beyond ±100 rad, a
/// payload outside [0, 1e4] kg and, for an identified sample, a frequency outside (0, 1e6] Hz,
/// a damping outside [0, 1) or a negative std. One rule for every reader (the CSV reader names
/// the line, fits name the sample index).
std::optional<std::string> sample_problem(const CalibrationSample& sample);

/// The calibration dataset: every stop of a calibration run, identified or not.
struct CalibrationDataset {
  /// Stops in measurement order.
  std::vector<CalibrationSample> samples;
  /// The controller's servo lag fitted from the same log's commanded and encoder angles, when
  /// the log had encoders (servo.hpp); the physics model carries it to the model command.
  std::optional<ServoEstimate> servo;

  /// Number of identified samples.
  [[nodiscard]] std::size_t identified_count() const;
  /// Number of failed samples.
  [[nodiscard]] std::size_t failed_count() const;
  /// Throws InvalidArgument naming the first bad sample ("sample 3: damping ratio 1.2 must be
  /// in [0, 1)").
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const CalibrationDataset&, const CalibrationDataset&) = default;
};

/// The interval one input covered in training.
struct InputRange {
  /// Smallest value seen [rad or kg].
  double min = 0.0;
  /// Largest value seen [rad or kg].
  double max = 0.0;
  /// True when the input moved by at least the fit's minimum range. An input that did not move
  /// (the paper's axes 1 and 6) carries no information: its terms are unidentifiable and the
  /// model assumes it has no effect (true by symmetry for axis 1, and for axis 6 with a payload
  /// symmetric about the flange axis), so predictions at other values are not flagged.
  bool varied = false;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const InputRange&, const InputRange&) = default;
};

/// What a model was trained on: the input box, the output spread and the sample counts.
struct TrainingRange {
  /// Per input (q1 … q6 [rad], payload [kg]).
  std::array<InputRange, kPoseInputCount> inputs{};
  /// Spread of the identified frequencies [Hz].
  InputRange frequency_hz{};
  /// Spread of the identified damping ratios.
  InputRange damping_ratio{};
  /// Identified samples the model was fitted to.
  std::size_t samples = 0;
  /// Failed samples of the dataset (reported, not used).
  std::size_t failed_samples = 0;

  /// Builds the range of a dataset's identified samples; an input is `varied` when its range
  /// is at least `min_joint_range_rad` (joints) or `min_payload_range_kg` (payload).
  static TrainingRange of(const CalibrationDataset& dataset, double min_joint_range_rad,
                          double min_payload_range_kg);
  /// True when every varied input of `inputs` lies inside its training interval (with a
  /// relative slack of 1e-9 of the interval, so grid points on the boundary are inside).
  [[nodiscard]] bool contains(const PoseInputs& inputs) const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const TrainingRange&, const TrainingRange&) = default;
};

/// A predicted mode with its uncertainty.
struct ModePrediction {
  /// Predicted undamped natural frequency [Hz], > 0.
  double frequency_hz = 0.0;
  /// Predicted damping ratio, in [0, 1).
  double damping_ratio = 0.0;
  /// Standard deviation of frequency_hz [Hz]: the spread of a new measurement at this pose.
  double frequency_std_hz = 0.0;
  /// Standard deviation of damping_ratio.
  double damping_std = 0.0;
  /// True when a varied input lies outside its training interval; the std is then widened.
  bool extrapolated = false;
  /// True when the model's raw output left the physical range (f ≤ 0, ζ < 0 or ζ ≥ 1) and was
  /// replaced by the nearest training extreme, with the std widened to the training spread.
  bool clamped = false;

  /// The predicted mode (frequency, damping).
  [[nodiscard]] Mode mode() const { return {frequency_hz, damping_ratio}; }
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ModePrediction&, const ModePrediction&) = default;
};

/// A model from pose and payload to the first mode. Implementations: QuadraticPoseModel here,
/// the physics grey-box model in settle::robot. Shared: fit through a PoseModelFitter,
/// cross_validate(), the model file of io.hpp.
class PoseModel {
 public:
  virtual ~PoseModel() = default;
  /// The model kind as the model file names it: "quadratic", "physics".
  [[nodiscard]] virtual std::string_view kind() const = 0;
  /// Predicts the mode at a pose [rad] and payload [kg]. Throws InvalidArgument for a
  /// non-finite angle or a negative or non-finite payload.
  [[nodiscard]] virtual ModePrediction predict(const JointPose& pose_rad,
                                               double payload_kg) const = 0;
  /// Predicts the lowest `count` modes (count ≥ 1), ascending in frequency, the first being
  /// predict()'s. A model that describes one mode (the quadratic one) returns that mode alone
  /// whatever `count` is, so callers shape every mode they are given. Throws as predict().
  [[nodiscard]] virtual std::vector<ModePrediction> predict_modes(const JointPose& pose_rad,
                                                                  double payload_kg,
                                                                  std::size_t count) const {
    (void)count;
    return {predict(pose_rad, payload_kg)};
  }
  /// What the model was trained on.
  [[nodiscard]] virtual const TrainingRange& training_range() const = 0;
  /// A copy of the model.
  [[nodiscard]] virtual std::unique_ptr<PoseModel> clone() const = 0;
};

/// Fits a model to a dataset (the dataset may contain failed samples; fitters skip them).
using PoseModelFitter = std::function<std::unique_ptr<PoseModel>(const CalibrationDataset&)>;

/// The space a quadratic model's output is fitted in.
enum class TargetTransform {
  identity,        ///< y itself: the paper's eq. 14
  log,             ///< ln y: relative errors weigh alike, the prediction stays positive
  inverse_square,  ///< 1/y²: for a frequency, proportional to compliance × inertia, which is
                   ///< linear in the payload and smooth in the pose (docs/pose_model.md)
};

/// "identity", "log", "inverse-square".
std::string_view to_string(TargetTransform transform);
/// Parses to_string()'s names; throws InvalidArgument listing them.
TargetTransform parse_target_transform(std::string_view name);

/// The outputs of a pose model.
enum class PoseOutput { frequency, damping };

/// The regressor of eq. 15: [1, x1 … x7, x1², x1x2, …, x1x7, x2², x2x3, …, x7²] (upper
/// triangle, row by row), for any seven inputs.
std::array<double, kQuadraticTermCount> quadratic_features(const PoseInputs& x);

/// Names of the 36 terms in quadratic_features() order: "1", "q1" … "q6", "payload",
/// "q1^2", "q1*q2", …, "payload^2".
const std::array<std::string, kQuadraticTermCount>& quadratic_term_names();

/// How a quadratic model is fitted.
struct QuadraticFitOptions {
  /// Space the frequency is fitted in. log is the default: on physics-like data it halves the
  /// held-out error of the paper's plain form and gives honest uncertainty; inverse_square has a
  /// lower median but a long tail at high frequencies (docs/pose_model.md has the numbers).
  TargetTransform frequency_transform = TargetTransform::log;
  /// Space the damping ratio is fitted in (log: the relative error is what matters, and the
  /// prediction stays positive).
  TargetTransform damping_transform = TargetTransform::log;
  /// Weight each sample by 1/std² of its (transformed) output instead of equally.
  bool weighted = false;
  /// A term is unidentifiable when the part of its standardised column orthogonal to the
  /// columns of the terms before it is smaller than this fraction of the column's norm.
  /// Exactly aliased terms leave ~1e-15; in (0, 1).
  double rank_tolerance = 1e-8;
  /// A joint whose training range is below this [rad] counts as not moved (encoder jitter on
  /// a fixed axis must not become a regressor). ≥ 0.
  double min_joint_range_rad = 1e-3;
  /// The payload counts as constant when its training range is below this [kg]. ≥ 0.
  double min_payload_range_kg = 1e-2;

  /// The paper's form: f and ζ fitted directly, unweighted.
  static QuadraticFitOptions paper();
  /// Throws InvalidArgument for a value outside its range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const QuadraticFitOptions&, const QuadraticFitOptions&) = default;
};

/// One output of a quadratic model, fitted in its transformed space z = g(y).
struct QuadraticOutputFit {
  /// The space z the output was fitted in.
  TargetTransform transform = TargetTransform::identity;
  /// Whether samples were weighted by 1/std² of z.
  bool weighted = false;
  /// Coefficients of the 36 terms of quadratic_features(u) in the standardised inputs u;
  /// exactly 0 for an unidentifiable term. Units: those of z.
  std::array<double, kQuadraticTermCount> coefficients{};
  /// (XᵀWX)⁻¹ over the identifiable terms (in term order, row-major, rank × rank), X the
  /// standardised design, W the weights normalised to mean 1: the leverage of a point with
  /// features x is xᵀ(XᵀWX)⁻¹x.
  std::vector<double> inverse_gram;
  /// Residual variance σ² of z at unit weight: Σ wᵢrᵢ² / (N − rank) [units of z, squared].
  double residual_variance = 0.0;
  /// Residual degrees of freedom N − rank, ≥ 1.
  std::size_t residual_dof = 0;
  /// 2-norm condition number of the weighted standardised design over the identifiable terms.
  double condition_number = 1.0;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const QuadraticOutputFit&, const QuadraticOutputFit&) = default;
};

/// The paper's quadratic model (eqs. 14–15), fitted by fit_quadratic().
///
/// Inputs are standardised before the features are formed, u_j = (x_j − center_j)/scale_j
/// with the training interval's midpoint and half-width, so the training box maps to
/// [−1, 1]⁷; an input that did not vary gets u_j = 0 and all its terms are unidentifiable.
///
/// Uncertainty (in the fitted space z, then mapped to y by the delta method): a new
/// measurement at features x has variance σ²(1 + h), h = xᵀ(XᵀWX)⁻¹x the leverage. Outside
/// the training box, with d = max_j (|u_j| − 1) > 0 over the varied inputs, the variance is
/// σ²((1 + d)⁶ + h): the error of a quadratic fit is dominated by the neglected cubic terms,
/// which grow as |u|³.
struct QuadraticPoseModel final : PoseModel {
  /// Version of the model file format of this kind.
  static constexpr int kFormatVersion = 1;

  /// The inputs and outputs the model was fitted to.
  TrainingRange training{};
  /// Standardisation centre of each input (training midpoint) [rad or kg].
  PoseInputs center{};
  /// Standardisation scale of each input (training half-width; 1 for an input that did not
  /// vary) [rad or kg].
  PoseInputs scale{1, 1, 1, 1, 1, 1, 1};
  /// Whether each of the 36 terms was identifiable from the data.
  std::array<bool, kQuadraticTermCount> identifiable{};
  /// The rank tolerance the fit used (QuadraticFitOptions::rank_tolerance).
  double rank_tolerance = 1e-8;
  /// The frequency output [Hz before the transform].
  QuadraticOutputFit frequency{};
  /// The damping output.
  QuadraticOutputFit damping{};

  [[nodiscard]] std::string_view kind() const override { return "quadratic"; }
  [[nodiscard]] ModePrediction predict(const JointPose& pose_rad, double payload_kg) const override;
  [[nodiscard]] const TrainingRange& training_range() const override { return training; }
  [[nodiscard]] std::unique_ptr<PoseModel> clone() const override;

  /// Number of identifiable terms (the numerical rank of the design).
  [[nodiscard]] std::size_t rank() const;
  /// Names of the unidentifiable terms, in term order.
  [[nodiscard]] std::vector<std::string> unidentifiable_terms() const;
  /// The standardised inputs u of a pose and payload (0 for inputs that did not vary).
  [[nodiscard]] PoseInputs standardise(const PoseInputs& inputs) const;
  /// The fitted value z of one output in its transformed space (no back-transform).
  [[nodiscard]] double transformed_value(PoseOutput output, const PoseInputs& inputs) const;
  /// Leverage h = xᵀ(XᵀWX)⁻¹x of a point for one output (dimensionless; its sum over the
  /// training points, weighted by their weights, is the rank).
  [[nodiscard]] double leverage(PoseOutput output, const PoseInputs& inputs) const;
  /// The coefficients in the paper's raw form: the 36 terms of quadratic_features(x) in the
  /// unstandardised inputs (joints in rad, payload in kg), units of z. Expanding the
  /// standardised polynomial gives the same values of z up to rounding.
  [[nodiscard]] std::array<double, kQuadraticTermCount> raw_coefficients(PoseOutput output) const;
  /// Throws InvalidArgument unless the fields are consistent (sizes, finite values, zero
  /// coefficients of unidentifiable terms, positive scales). Model file readers call it.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  /// Field-by-field equality (the PoseModel interface has no state to compare).
  friend bool operator==(const QuadraticPoseModel& a, const QuadraticPoseModel& b);
};

/// Fits the quadratic model to the identified samples of a dataset.
///
/// Terms are examined in eq. 15's order (constant, linear, square, cross) and a term is kept
/// when its standardised column is not within `rank_tolerance` of the span of the kept terms
/// before it, so aliased terms are reported by their natural names (axis 1 held at c makes
/// q1 = c·1 aliased with the constant: "q1" is unidentifiable, not "1"). The kept columns are
/// solved by column-pivoting Householder QR. Throws InvalidArgument for a bad sample (index
/// named), bad options, a weighted fit whose stds are all 0 (a std below 1 % of the median
/// std is raised to it, so one overconfident stop cannot dominate) or a non-positive target
/// under a log or inverse-square transform; NoResult when there are no identified samples or no
/// more identified samples than identifiable terms (no residual degree of freedom).
QuadraticPoseModel fit_quadratic(const CalibrationDataset& dataset,
                                 const QuadraticFitOptions& options = {});

/// A PoseModelFitter fitting quadratic models with `options`.
PoseModelFitter quadratic_fitter(const QuadraticFitOptions& options = {});

/// Statistics of the relative prediction error |ŷ − y| / y of one output over a sample set.
struct ErrorStatistics {
  /// Median relative error, dimensionless (0.01 = 1 %).
  double median = 0.0;
  /// 95th percentile (linear interpolation between order statistics).
  double p95 = 0.0;
  /// Mean relative error.
  double mean = 0.0;
  /// Largest relative error.
  double max = 0.0;
  /// Fraction of samples with |ŷ − y| ≤ 2 σ̂, σ̂ the predicted std: ≈ 0.95 when the
  /// uncertainty is honest.
  double within_2std = 0.0;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const ErrorStatistics&, const ErrorStatistics&) = default;
};

/// Errors of a model's predictions against measured (or true) modes.
struct PredictionErrorSummary {
  /// Samples compared (identified samples only).
  std::size_t samples = 0;
  /// How many of them were predicted as extrapolated.
  std::size_t extrapolated = 0;
  /// Relative frequency error.
  ErrorStatistics frequency{};
  /// Relative damping error.
  ErrorStatistics damping{};

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const PredictionErrorSummary&, const PredictionErrorSummary&) = default;
};

/// Compares predictions with the identified samples they belong to (same length, same
/// order; failed samples are not allowed). Throws InvalidArgument on a length mismatch, an
/// empty set or a failed sample.
PredictionErrorSummary summarise_prediction_errors(std::span<const CalibrationSample> truth,
                                                   std::span<const ModePrediction> predictions);

/// Predicts every identified sample of `held_out` with `model` and summarises the errors.
/// Throws NoResult when `held_out` has no identified sample.
PredictionErrorSummary evaluate_pose_model(const PoseModel& model,
                                           const CalibrationDataset& held_out);

/// How cross_validate() splits the data.
struct CrossValidationOptions {
  /// Number of folds K, ≥ 2.
  std::size_t folds = 5;
  /// Seed of the shuffle that assigns samples to folds (SplitMix64 + Fisher–Yates, the same
  /// on every platform).
  std::uint64_t seed = 1;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const CrossValidationOptions&, const CrossValidationOptions&) = default;
};

/// The summary a model file records.
struct CrossValidationSummary {
  /// Number of folds.
  std::size_t folds = 0;
  /// Shuffle seed.
  std::uint64_t seed = 0;
  /// Out-of-fold errors over all identified samples.
  PredictionErrorSummary errors{};

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const CrossValidationSummary&, const CrossValidationSummary&) = default;
};

/// Out-of-fold predictions of a K-fold cross-validation.
struct CrossValidationResult {
  /// The summary of the out-of-fold errors.
  CrossValidationSummary summary{};
  /// Dataset index of each identified sample, in dataset order.
  std::vector<std::size_t> sample_index;
  /// Fold (0 … K−1) each identified sample was held out in.
  std::vector<std::size_t> fold;
  /// The prediction of each identified sample by the model fitted without its fold.
  std::vector<ModePrediction> predictions;

  friend bool operator==(const CrossValidationResult&, const CrossValidationResult&) = default;
};

/// K-fold cross-validation of a fitter over the identified samples of a dataset: samples are
/// shuffled with the seed and dealt into K folds of sizes differing by at most one; each fold
/// is predicted by a model fitted to the others (plus the failed samples, which fitters skip).
/// Throws InvalidArgument for K < 2; NoResult when there are fewer identified samples than
/// folds or a fold's training set cannot be fitted (the message names the fold).
CrossValidationResult cross_validate(const CalibrationDataset& dataset,
                                     const PoseModelFitter& fitter,
                                     const CrossValidationOptions& options = {});

/// The `fraction` quantile of `values` (0.5: the median), by linear interpolation between
/// order statistics (Hyndman & Fan 1996, type 7; numpy's default); NaN for no values. The one
/// quantile every settle statistic uses.
double percentile(std::vector<double> values, double fraction);

}  // namespace settle
