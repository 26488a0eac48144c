#pragma once
/// \file identify.hpp
/// Identification of the residual vibration from accelerometer recordings: stop detection,
/// choice of the free-decay window, pre-processing (offset removal, band-limiting and
/// decimation of high-rate records, clipped samples, quantisation, non-uniform time stamps),
/// and four estimators of the modes (frequency, damping ratio, amplitude, phase) with their
/// standard deviations:
///
/// - the paper's two-peak logarithmic decrement (eqs. 10–12, with its ω_d / ω_n slip fixed),
/// - a multi-peak logarithmic-decrement regression,
/// - the Matrix Pencil (Hua & Sarkar 1990) with an SVD-based automatic model order,
/// - nonlinear least squares (Levenberg–Marquardt) of all modes together,
///
/// and `auto`, the default: Matrix Pencil seeding nonlinear least squares, which reaches the
/// Cramér–Rao bound (see docs/identification.md for the Monte Carlo study).
///
/// Invalid input (mismatched sizes, non-finite values, non-increasing time, options out of
/// range) throws a settle::Error subclass; an expected outcome such as "no decaying mode in
/// this record" comes back as IdentifyResult::status, never as a made-up mode.

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/mode.hpp"
#include "settle/range.hpp"

namespace settle {

/// The estimators `identify()` can use, by their CLI names.
enum class IdentifyMethod {
  /// "auto": Matrix Pencil with automatic order, refined by nonlinear least squares.
  automatic,
  /// "matrix-pencil": the Matrix Pencil estimates alone (amplitudes by linear least squares).
  matrix_pencil,
  /// "log-decrement": regression over all peaks of the decay (dominant mode only).
  log_decrement,
  /// "two-peak": the paper's eqs. 10–12 on the first two peaks (dominant mode only).
  two_peak,
  /// "nls": nonlinear least squares seeded from the peaks of the periodogram (no Matrix Pencil).
  nls,
};

/// All methods, in the order the CLI lists them.
inline constexpr IdentifyMethod kAllIdentifyMethods[] = {
    IdentifyMethod::automatic, IdentifyMethod::matrix_pencil, IdentifyMethod::log_decrement,
    IdentifyMethod::two_peak, IdentifyMethod::nls};

/// The CLI name of a method ("auto", "matrix-pencil", "log-decrement", "two-peak", "nls").
std::string_view to_string(IdentifyMethod method);

/// Parses a CLI name; throws InvalidArgument listing the known names otherwise.
IdentifyMethod parse_identify_method(std::string_view name);

/// What came out of an identification.
enum class IdentifyStatus {
  /// At least one decaying mode was found.
  ok,
  /// The record carries no signal: constant, or varying by at most one quantisation step.
  no_signal,
  /// The record varies but holds no significant decaying oscillation (e.g. white noise, a
  /// persistent sinusoid, a slow drift). A mode must decay by more than 3 standard deviations
  /// of its damping and lose at least 2 % of its amplitude over the window.
  no_decaying_mode,
  /// Something oscillates, but the decay window holds fewer than two cycles of it.
  too_few_cycles,
};

/// The name of a status ("ok", "no-signal", "no-decaying-mode", "too-few-cycles").
std::string_view to_string(IdentifyStatus status);

/// One identified mode: s(t) = A e^{−ζ ω_n τ} cos(ω_d τ + φ), τ = t − segment start.
struct IdentifiedMode {
  /// Undamped natural frequency f_n = ω_n / 2π [Hz].
  double frequency_hz = 0.0;
  /// Damping ratio ζ, dimensionless (> 0 for a reported mode).
  double damping_ratio = 0.0;
  /// Amplitude A at the start of the segment, in the units of the signal (e.g. g).
  double amplitude = 0.0;
  /// Phase φ at the start of the segment [rad], in (−π, π].
  double phase_rad = 0.0;
  /// Standard deviation of frequency_hz [Hz]: the fit's covariance (noise), plus the spread of
  /// the mode over the window where the record shows one (a frequency drifting with amplitude).
  double frequency_std_hz = 0.0;
  /// Standard deviation of damping_ratio, the same way.
  double damping_std = 0.0;
  /// Standard deviation of amplitude, in the units of the signal.
  double amplitude_std = 0.0;
  /// Signal-to-noise ratio of the mode at the segment start, 10 log10(A² / 2σ²) [dB], with σ
  /// the noise standard deviation of the input samples.
  double snr_db = 0.0;
  /// Displacement amplitude at the segment start, amplitude / ω_n², in the units of the signal
  /// times s² (metres for a signal in m/s², multiply by 9.80665 m/s² for one in g): how far the
  /// mode moves the sensor, what a shaper has to cancel. `amplitude` is the acceleration.
  double displacement_amplitude = 0.0;
  /// True for the mode of the result with the largest displacement amplitude (one per result).
  bool dominant = false;

  /// The mode as a validated settle::Mode (throws InvalidArgument if ζ ∉ [0, 1)).
  [[nodiscard]] Mode mode() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const IdentifiedMode&, const IdentifiedMode&) = default;
};

/// The part of the record that was fitted: [start_s, end_s], samples [begin, end) of the input.
struct Segment {
  /// Time of the first sample of the free-decay window [s].
  double start_s = 0.0;
  /// Time of the last sample of the free-decay window [s].
  double end_s = 0.0;
  /// Index of the first input sample of the window.
  std::size_t begin = 0;
  /// One past the index of the last input sample of the window.
  std::size_t end = 0;
  /// end_s − start_s [s].
  [[nodiscard]] double duration_s() const { return end_s - start_s; }
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Segment&, const Segment&) = default;
};

/// Options of `identify()`. Defaults suit accelerometer records of robot arms.
struct IdentifyOptions {
  /// Estimator.
  IdentifyMethod method = IdentifyMethod::automatic;
  /// Number of modes wanted, the most important by displacement amplitude; 0 reports every
  /// significant decaying mode.
  std::size_t modes = 0;
  /// Only modes with frequency in this band [Hz] are searched for and reported; the record is
  /// band-limited to just above its upper edge. Absent: up to 1.25 times the highest peak of
  /// the record's spectrum within −30 dB of the strongest (records faster than ~2 kHz are
  /// looked at up to ~900 Hz).
  std::optional<Range> band_hz;
  /// The window starts at this time [s], exactly. Absent: at the start of the free decay,
  /// found in the record: after the motion before it (where the slowly varying rigid-body
  /// acceleration comes to rest) and before the next, at the first swing of the decay, then
  /// moved back as far as the fitted model still explains the samples.
  std::optional<double> start_s;
  /// The window ends no later than this time [s]; absent: the end of the record.
  std::optional<double> end_s;
  /// Sensor range in the units of the signal (e.g. 16 for ±16 g): samples with |x| at or above
  /// it are clipped. 0: clipped runs are detected as repeated samples at the record's extremes.
  double sensor_range = 0.0;
  /// Quantisation step in the units of the signal (e.g. 0.488e-3 for 0.488 mg/LSB in g); it
  /// bounds the noise from below. 0: detected from the sample values (0 if not quantised).
  double quantum = 0.0;
  /// Samples per cycle of the highest mode of interest after decimation, in [8, 40]; records
  /// sampled faster than this are band-limited and decimated first.
  double samples_per_cycle = 16.0;
  /// The window ends where the fitted envelope falls below this multiple of the noise
  /// standard deviation, in (0, 100].
  double noise_floor_ratio = 1.0;

  /// Throws InvalidArgument naming the first option out of range.
  void validate() const;
  friend bool operator==(const IdentifyOptions&, const IdentifyOptions&) = default;
};

/// Everything `identify()` found, or why it found nothing.
struct IdentifyResult {
  /// ok, or why there is no mode.
  IdentifyStatus status = IdentifyStatus::no_decaying_mode;
  /// For a status other than ok, the reason in words; for ok, warnings (may be empty).
  std::string message;
  /// The estimator used.
  IdentifyMethod method = IdentifyMethod::automatic;
  /// The free-decay window.
  Segment segment;
  /// Decaying modes, sorted by frequency, the one with the largest displacement flagged
  /// `dominant` (empty unless status is ok).
  std::vector<IdentifiedMode> modes;
  /// Oscillations fitted alongside the modes whose decay is not significant (a mains line, a
  /// persistent vibration); not modes, listed for diagnosis.
  std::vector<IdentifiedMode> persistent;
  /// Removed DC / gravity offset, in the units of the signal.
  double offset = 0.0;
  /// Standard deviation σ of the noise of one input sample (residual of the fit, referred to
  /// the input rate), in the units of the signal.
  double noise_std = 0.0;
  /// Fraction of the window's variance the fitted model explains, in [0, 1].
  double r_squared = 0.0;
  /// Fit quality: residual standard deviation over the noise floor (the median level of the
  /// residual's spectrum). ≈ 1 when the model explains everything but white noise; well above
  /// 1 when the modes drift over the window or something unmodelled remains.
  double misfit = 1.0;
  /// Sample rate of the input [Hz] (the median rate when the time stamps are non-uniform).
  double sample_rate_hz = 0.0;
  /// Sample rate the estimator saw after decimation [Hz].
  double fit_sample_rate_hz = 0.0;
  /// Decimation factor (1: the input rate was used).
  std::size_t decimation = 1;
  /// Number of samples the estimator fitted.
  std::size_t fit_samples = 0;
  /// Number of signal components of the model (Matrix Pencil order, or fitted oscillations).
  std::size_t model_order = 0;
  /// Number of clipped input samples found (excluded from the window).
  std::size_t clipped_samples = 0;
  /// Quantisation step used (given or detected), in the units of the signal; 0 if none.
  double quantum = 0.0;
  /// True when non-uniform time stamps were resampled onto a uniform grid.
  bool resampled = false;
  /// For three-axis input: the unit direction the axes were projected on (else empty).
  std::vector<double> direction;
  /// Iterations of the nonlinear least-squares fit (0 for the non-iterative methods).
  std::size_t iterations = 0;
  /// False when the nonlinear fit stopped at the iteration limit.
  bool converged = true;

  /// True when status is ok.
  [[nodiscard]] bool ok() const { return status == IdentifyStatus::ok; }
  /// The mode flagged dominant (largest displacement amplitude), or nullptr without modes.
  [[nodiscard]] const IdentifiedMode* dominant() const;
  friend bool operator==(const IdentifyResult&, const IdentifyResult&) = default;
};

/// Identifies the modes of the free decay in a record sampled at `time_s` (strictly
/// increasing, uniform or not) with values `signal` (same size, finite, ≥ 16 samples).
/// Throws InvalidData on malformed data (sizes, non-finite values, non-increasing time),
/// InvalidArgument on bad options; an empty result comes back as a status.
IdentifyResult identify(std::span<const double> time_s, std::span<const double> signal,
                        const IdentifyOptions& options = {});

/// The same for uniformly sampled data starting at t = 0; sample_rate_hz > 0 and finite.
IdentifyResult identify(std::span<const double> signal, double sample_rate_hz,
                        const IdentifyOptions& options = {});

/// Three-axis (or any number of axes) record: removes each axis' offset, projects the axes on
/// the direction of largest residual motion (principal axis of the samples after the start
/// of the decay) and identifies the projection. `axes[k]` has the size of `time_s`.
IdentifyResult identify_principal(std::span<const double> time_s,
                                  std::span<const std::vector<double>> axes,
                                  const IdentifyOptions& options = {});

/// The unit direction of largest motion of the axes over samples [begin, end): the principal
/// eigenvector of their covariance (offsets removed). Sign chosen so its largest component is
/// positive. Throws InvalidData on mismatched sizes or an empty range.
std::vector<double> principal_direction(std::span<const std::vector<double>> axes,
                                        std::size_t begin, std::size_t end);

/// Options of stop detection in a log with joint commands.
struct StopOptions {
  /// A joint moves while |dq/dt| of its command exceeds this [rad/s] (> 0).
  double speed_threshold_rad_s = 1e-4;
  /// A stop counts only if the commands then rest at least this long [s] (≥ 0).
  double min_rest_s = 0.2;
  /// Throws InvalidArgument naming the first option out of range.
  void validate() const;
  friend bool operator==(const StopOptions&, const StopOptions&) = default;
};

/// One stop of a commanded motion: the commands rest from `index` to `end_index`.
struct Stop {
  /// First sample at which every commanded joint speed is back to zero after a move.
  std::size_t index = 0;
  /// Time of that sample [s].
  double time_s = 0.0;
  /// One past the last resting sample (where the next move starts, or the record ends).
  std::size_t end_index = 0;
  /// Time of the last resting sample [s].
  double end_s = 0.0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Stop&, const Stop&) = default;
};

/// Every stop in a log: the commanded speed of every joint (finite differences of `joints[j]`,
/// joint positions [rad], each the size of `time_s`) returns below the threshold after a
/// move and stays there at least `min_rest_s`. Throws InvalidData on malformed data.
std::vector<Stop> find_stops(std::span<const double> time_s,
                             std::span<const std::vector<double>> joints,
                             const StopOptions& options = {});

/// Identifies the free decay after every stop of the log: each window runs from the stop to
/// the next move (options.end_s further restricts it), and the decay's start is found inside
/// it from the signal (the arm still moves when its commands stop: the servo lags, settles);
/// options.start_s, if later than a stop, starts that window exactly there. One result per
/// stop, in order (too_few_cycles for a rest of fewer than 16 samples).
std::vector<IdentifyResult> identify_stops(std::span<const double> time_s,
                                           std::span<const double> signal,
                                           std::span<const std::vector<double>> joints,
                                           const IdentifyOptions& options = {},
                                           const StopOptions& stop_options = {});

/// Cramér–Rao bound of the modes of s(t_n) = c + Σ_k A_k e^{−ζ_k ω_k t_n} cos(ω_dk t_n + φ_k)
/// sampled at t_n = n / sample_rate_hz (n = 0 … samples − 1) in white Gaussian noise of
/// standard deviation noise_std: the exact inverse Fisher information of all parameters
/// (frequency, damping, amplitude and phase of every mode, plus the offset c if
/// `unknown_offset`). Returned as IdentifiedModes holding the truth and, in the *_std fields,
/// the bound's standard deviations. Throws InvalidArgument on bad arguments.
std::vector<IdentifiedMode> cramer_rao_bound(std::span<const IdentifiedMode> modes,
                                             double sample_rate_hz, std::size_t samples,
                                             double noise_std, bool unknown_offset = true);

}  // namespace settle
