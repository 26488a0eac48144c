#pragma once
// Private pieces of the identification shared between its source files: the internal model,
// the estimators (identify_fit.cpp), the signal processing (identify_signal.cpp) and the stages
// of one identification. Not installed, not part of the API.

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/identify.hpp"

namespace settle::detail {

/// The median (the upper middle value for an even count) of `v`; 0 for none.
inline double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// One damped oscillation of the internal model, e^{−σ τ} (a cos ωτ + b sin ωτ), with σ [1/s]
// the decay rate ζω_n, ω [rad/s] the damped angular frequency and τ [s] the time since the
// reference instant. Equivalently Re(C e^{λτ}) with C = a − ib and λ = −σ + iω.
struct Component {
  double sigma = 0.0;
  double omega = 0.0;
  double a = 0.0;
  double b = 0.0;
  [[nodiscard]] double amplitude() const;
};

// Samples an estimator sees: times τ [s] relative to the reference instant and values.
// `uniform` samples satisfy tau[n] = tau[0] + n / rate_hz.
struct Samples {
  std::vector<double> tau;
  std::vector<double> y;
  double rate_hz = 0.0;
  bool uniform = true;
  [[nodiscard]] std::size_t size() const { return y.size(); }
};

// A model c + Σ components fitted to Samples. `covariance` is over the parameter vector
// θ = [c, σ_0, ω_0, a_0, b_0, σ_1, …] (1 + 4K square); the noise variance is `noise_var`
// (per fitted sample, unscaled).
struct ModelFit {
  double offset = 0.0;
  std::vector<Component> components;
  Eigen::MatrixXd covariance;
  double rss = 0.0;
  double noise_var = 0.0;
  std::size_t iterations = 0;
  bool converged = true;
  std::size_t order = 0;
};

// y − model at every sample.
std::vector<double> residuals(const Samples& s, double offset,
                              const std::vector<Component>& components);

// Energy Σ_n of a component's samples.
double component_energy(const Samples& s, const Component& c);

// Least-squares offset and amplitudes (a, b) of `components` for fixed (σ, ω); returns false
// if the basis is rank deficient. Writes the residual sum of squares.
bool solve_amplitudes(const Samples& s, std::vector<Component>& components, double& offset,
                      double& rss);

// Covariance of θ for the model at its current parameters, for noise variance `noise_var`:
// noise_var (JᵀJ)⁻¹. Without `with_offset` the offset is known (its row and column are 0).
// Returns an empty matrix when JᵀJ is singular.
Eigen::MatrixXd model_covariance(const Samples& s, double offset,
                                 const std::vector<Component>& components, double noise_var,
                                 bool with_offset = true);

// Matrix Pencil (Hua & Sarkar 1990) on uniform samples: Hankel matrix of pencil parameter
// L = min(N/3, max_pencil), order from the singular values (those above the white-noise bulk
// edge, estimated from the median singular value), at least `min_order`. Returns the
// oscillatory poles (one per conjugate pair, 0 < ω < π rate) as components with zero
// amplitudes, and the order chosen.
std::vector<Component> matrix_pencil(std::span<const double> y, double rate_hz,
                                     std::size_t min_order, std::size_t& order,
                                     std::size_t max_pencil = 160);

// Levenberg–Marquardt over θ from the seed; the covariance is left empty (the caller scales
// it). Converged when no step lowers the RSS or a step lowers it by less than 1e-4 of the
// residual variance (no parameter then moves by 1 % of its standard deviation); otherwise
// stops after `max_iterations` with converged = false.
ModelFit nonlinear_fit(const Samples& s, std::vector<Component> seed, double offset_seed,
                       std::size_t max_iterations = 200);

// Peaks of the periodogram of uniform samples (right half of a Hann window, 4x zero-padding,
// the peak tests of spectral_peaks): up to `max_count` components seeded at the peak
// frequencies between fmin and fmax [Hz], strongest first, with the decay from the width.
std::vector<Component> periodogram_seeds(std::span<const double> y, double rate_hz,
                                         std::size_t max_count, double fmin_hz, double fmax_hz);

// Noise standard deviation of uniform samples from the median of their periodogram (robust
// to a few narrow-band components).
double periodogram_noise_std(std::span<const double> y);

// Multi-peak logarithmic-decrement regression on uniform samples (dominant mode only).
// Returns an empty fit when fewer than four usable peaks are found.
ModelFit log_decrement(const Samples& s, double noise_std);

// The paper's two-peak method (eqs. 10–12, ω_d / ω_n slip fixed) on the first two maxima.
ModelFit two_peak(const Samples& s, double noise_std);

// A linear-phase low-pass FIR for decimation by `factor` (Kaiser window, 70 dB): passband
// up to passband_hz, cutoff at the decimated Nyquist frequency, so the decimated noise stays
// close to white in the passband. Odd length; delay (length − 1) / 2 samples.
struct Decimator {
  std::vector<double> taps;
  std::size_t factor = 1;
  double rate_hz = 0.0;
  [[nodiscard]] std::size_t delay() const { return (taps.size() - 1) / 2; }
  // Complex gain for Re(C e^{λt}) with λ = −σ + iω [1/s], the filter centred on its delay.
  [[nodiscard]] std::complex<double> gain(std::complex<double> lambda) const;
  // Σh²: the filter's gain for the variance of white noise.
  [[nodiscard]] double tap_energy() const;
  // Ratio of the noise variance the decimated samples carry near DC (as if white) to their
  // actual variance: 1 / (factor Σh²).
  [[nodiscard]] double noise_correction() const;
};

// With stopband_hz in (passband_hz, rate_hz / 2), the transition ends there instead (a
// sharper, longer filter, also for factor 1).
Decimator design_decimator(double rate_hz, std::size_t factor, double passband_hz,
                           double stopband_hz = 0.0);

// Filtered and decimated samples: output j is centred on input j·factor + delay(); only
// outputs whose whole support lies inside x (the filter's edges are discarded).
std::vector<double> decimate(std::span<const double> x, const Decimator& d);

// Frequencies [Hz] of the local maxima of the power spectrum of x (block-averaged to at most
// ~2 kHz first, right half of a Hann window), strongest first, with their amplitudes relative to
// the largest and their half-power widths, restricted to [fmin, fmax]. With `differentiate`
// the spectrum is that of the first difference (what varies slowly, a robot's motion, is
// suppressed by the square of its frequency against the modes), the amplitudes divided back.
struct SpectralPeak {
  double frequency_hz = 0.0;
  double relative_amplitude = 0.0;
  // Full width at half power beyond the window's own resolution [Hz]: about σ/π for a mode.
  double width_hz = 0.0;
};
std::vector<SpectralPeak> spectral_peaks(std::span<const double> x, double rate_hz, double fmin_hz,
                                         double fmax_hz, bool differentiate = false);

// A linear-phase band-pass FIR (Kaiser window) at `rate_hz`: cut-offs low_cut_hz and
// high_cut_hz (0 or beyond Nyquist: that edge open), transition band `transition_hz` wide
// around each, `attenuation_db` in the stopbands. Returned as a Decimator of factor 1, whose
// gain() maps a damped exponential through it exactly.
Decimator design_bandpass(double rate_hz, double low_cut_hz, double high_cut_hz,
                          double transition_hz, double attenuation_db = 50.0);

// In-place radix-2 FFT of a power-of-two length vector.
void fft(std::vector<std::complex<double>>& a);

// ---- the stages of one identification ---------------------------------------------------------
// identify() runs them in order (identify.cpp): the window the options allow (1), the clipped
// samples (2), a uniform grid (3), the free decay between motions (4), the band and its
// decimating filter (5), the start of the decay (6), the samples the estimators see (7), the
// estimate with the window's start and end moved to what the model explains (8), the modes
// it classifies (9) and the verdict (10). identify_window.cpp holds stages 1–7 and the
// window's moves, identify_estimate.cpp stage 8, identify_modes.cpp stage 9 (and the
// Cramér–Rao bound), identify.cpp stage 10.

// The time of every sample: the given stamps, or i / rate for a uniform record (which then
// needs no array of its own).
class TimeAxis {
 public:
  explicit TimeAxis(std::span<const double> stamps) : stamps_(stamps), size_(stamps.size()) {}
  TimeAxis(std::size_t size, double rate_hz) : size_(size), rate_hz_(rate_hz) {}
  double operator[](std::size_t i) const {
    return stamps_.empty() ? static_cast<double>(i) / rate_hz_ : stamps_[i];
  }
  [[nodiscard]] std::size_t size() const { return size_; }
  [[nodiscard]] double front() const { return (*this)[0]; }
  [[nodiscard]] double back() const { return (*this)[size_ - 1]; }
  [[nodiscard]] bool stamped() const { return !stamps_.empty(); }
  [[nodiscard]] std::span<const double> stamps() const { return stamps_; }
  // First index whose time is >= `time` (size() if none).
  [[nodiscard]] std::size_t index_at(double time) const {
    if (stamped())
      return static_cast<std::size_t>(std::lower_bound(stamps_.begin(), stamps_.end(), time) -
                                      stamps_.begin());
    const double k = std::ceil(time * rate_hz_ - 1e-9);
    return k <= 0.0 ? 0 : std::min(size_, static_cast<std::size_t>(k));
  }

 private:
  std::span<const double> stamps_;
  std::size_t size_ = 0;
  double rate_hz_ = 0.0;
};

// Throws InvalidData unless `values` has as many samples as `time_s`, every one finite; `what`
// names the series in the message.
void check_series(std::span<const double> time_s, std::span<const double> values,
                  std::string_view what);

// Throws InvalidData unless every time is finite and the times increase strictly.
void check_time(std::span<const double> time_s);

// Quantisation step of the samples: the smallest non-zero step between neighbours, or an
// integer fraction of it, when every value is an integer multiple of it from the first
// (within 1 %); 0 when the values are not quantised.
double detect_quantum(std::span<const double> record);

// Indices of clipped samples: at or beyond the sensor range if it is known (> 0); otherwise
// runs of equal samples at the record's maximum or minimum that a free decay would not
// produce, and an isolated extreme no band-limited signal reaches.
std::vector<std::size_t> clipped_samples(std::span<const double> x, double sensor_range,
                                         double quantum);

// True for the methods that fit a model to every sample (auto, nls, matrix-pencil); the
// others read peaks.
bool is_model_based(IdentifyMethod method);

// Significance: a component must carry this many times the noise variance in energy. A
// component fitted to white noise collects about 2 ln N (the largest of N periodogram
// ordinates, with damping as a further free parameter), so 2 ln N + 20 keeps false modes out
// (none in the white-noise tests) while a mode at 0 dB SNR passes easily.
double significance_threshold(std::size_t samples);

// Wilson–Hilferty approximation of the upper quantile of χ² with k degrees of freedom at
// standard normal deviate z (3.09: 0.1 %; 2.33: 1 %); within 1 % of the exact one for k ≥ 2.
double chi2_quantile(double k, double z);

// Undamped natural frequency [Hz] of a component.
double natural_hz(const Component& c);

// The importance of a mode to a shaper: its displacement amplitude, the acceleration amplitude
// over ω_n². What a robot's end-effector overshoots by is the displacement; a high mode carries
// a large acceleration for a tiny motion.
double displacement_of(double amplitude, double frequency_hz);

// The noise floor a decaying component is compared with: the white noise of the fitted
// samples (standard deviation floor_std at rate_hz) within the component's own bandwidth,
// max(σ/π, 1/T) Hz: what an envelope detector tuned to it sees.
double component_floor(const Component& c, double floor_std, double window_s, double rate_hz);

// The components re-referenced to a start `shift_s` earlier: Re(C e^{λτ}) = Re(C' e^{λτ'}),
// τ' = τ + shift, C' = C e^{−λ shift}.
std::vector<Component> shifted(std::vector<Component> comps, double shift_s);

// Two tests of whether the model explains a stretch of residuals: their power over a quarter
// period (`block` samples) of the slowest oscillation against the fit's residual variance
// (0.1 % χ² point), and their mean over a whole period (`period` samples) against its standard
// deviation (4 σ; the noise's density near DC is noise_correction times its variance). A
// misfit of the modes themselves (a mode drifting with amplitude) is oscillatory and averages
// out of the mean; a motion, a servo's exponential settling, an impact does not.
struct Consistency {
  std::size_t block = 3, period = 3;
  double chi2_limit = 0.0, var = 0.0, mean_var = 0.0;
  Consistency(const ModelFit& fit, double grid_rate, double noise_correction);
  [[nodiscard]] bool power_ok(std::span<const double> r) const;
  [[nodiscard]] bool mean_ok(std::span<const double> r) const;
};

// Stage 1. The input samples that options.start_s and options.end_s allow, as result.segment
// (InvalidArgument when they hold fewer than two); sets result.sample_rate_hz (their median
// rate) and result.quantum (the option's, or detect_quantum() of them). Returns false, with
// status no_signal and the offset at mid-range, when they vary by at most one quantisation
// step.
bool allowed_window(const TimeAxis& t, std::span<const double> x, const IdentifyOptions& options,
                    IdentifyResult& result);

// Stage 2. The first input sample of result.segment after its last clipped one
// (clipped_samples() with options.sensor_range and result.quantum); sets
// result.clipped_samples.
std::size_t after_clipping(std::span<const double> x, const IdentifyOptions& options,
                           IdentifyResult& result);

// The record from its first usable input sample on, on a uniform grid: made by stage 3, its
// free-decay stretch found by stage 4.
struct UniformRecord {
  // The input samples [first, end) it covers.
  std::size_t first = 0, end = 0;
  // True when the grid is the input's own samples `input`; else `resampled` holds them.
  bool uniform = true;
  std::span<const double> input;
  std::vector<double> resampled;
  // Grid samples in use, and their rate [Hz].
  std::size_t size = 0;
  double rate = 0.0;
  // Stage 4: the free decay starts at grid sample `base` at the earliest; the motion before
  // it may have ended as early as `earliest`. `peaks` are the spectral peaks from `base` on,
  // strongest first; `offset` the median of those samples (gravity, the sensor's bias).
  std::size_t base = 0, earliest = 0;
  std::vector<SpectralPeak> peaks;
  double offset = 0.0;

  // The grid samples in use (still carrying the offset).
  [[nodiscard]] std::span<const double> samples() const {
    return (uniform ? input : std::span<const double>(resampled)).first(size);
  }
  // Duration of the samples from `base` on [s].
  [[nodiscard]] double stretch_s() const { return static_cast<double>(size - base - 1) / rate; }
};

// Stage 3. The input samples [first, end) on a uniform grid: the samples themselves, at rate
// (end − first − 1) / (t[end − 1] − t[first]), when the stamps' jitter is at most 0.1 % of
// their median interval (below that it is the rounding of printed time stamps); otherwise
// their cubic Lagrange resampling at the median interval from t[first] on (exact for cubics,
// so its error at the rates a free decay is recorded at is far below the noise). Throws
// InvalidData naming the largest gap when the grid would hold more than 4 points per input
// sample (a gap in the stamps).
UniformRecord uniform_record(const TimeAxis& t, std::span<const double> x, std::size_t first,
                             std::size_t end);

// Stage 4. Unless options.start_s is given, the free decay between motions: the stretch where
// the record's slowly varying part (the arm's rigid-body acceleration) rests, after the motion
// before it and up to the next (find_decay_region, for resonances in the options' band below
// 0.45 times the rate). Sets record.base, record.earliest and record.peaks and ends the
// record (size, end) where the stretch ends; with a start given, or no stretch apart from the
// whole record, the record stays whole and the peaks are its own. Sets record.offset.
void find_free_decay(const TimeAxis& t, const IdentifyOptions& options, UniformRecord& record);

// The band of the modes (stage 5) and the filter that band-limits and decimates to it.
struct Band {
  // Modes are reported between low_hz and report_high_hz [Hz].
  double low_hz = 0.0, report_high_hz = 0.0;
  // The highest frequency of interest, and the filter's passband edge (1.25 times it, at most
  // 0.45 times the rate) [Hz].
  double high_hz = 0.0, passband_hz = 0.0;
  // The strongest spectral peak of the record in the reported band [Hz], 0 if none.
  double dominant_hz = 0.0;
  // The linear-phase FIR and its decimation factor (decimator.factor).
  Decimator decimator;
};

// Stage 5. The options' band, or up to the highest spectral peak of the record that clears the
// noise and lies within −30 dB of the strongest (with options.modes = N, the N most important
// by displacement, within −60 dB); a short-lived mode's peak is lower than its amplitude
// suggests by its decay time, hence the wide margin. The decimation factor gives
// options.samples_per_cycle samples per cycle of high_hz, halved until the filter and 12
// decimated samples fit in the record from base on (fit_decimator). An FIR whose edges are
// discarded maps e^{λt} to H(λ) e^{λt} exactly once its support lies inside the decay, so
// frequency and damping pass untouched and the amplitude is corrected by H(λ) (a
// forward–backward IIR would leave start-up transients that decay only slowly).
Band band_of(const UniformRecord& record, const IdentifyOptions& options);

// Halves band.decimator's factor (redesigning the filter, factor 1: no filter) until the filter
// and 12 decimated samples fit in `samples` samples at `rate` [Hz], or the factor is 1.
void fit_decimator(Band& band, double rate, std::size_t samples);

// Stage 6. The start of the decay as a grid sample of the record, at or after record.base:
// record.base when options.start_s is given; else where the envelope of the band-limited
// samples first reaches 80 % of its largest value (an impact from rest, a stretch that begins
// while the motion's last vibration swings out). The envelope is √(y² + (y'/ω)²) at the
// dominant peak (else at band.high_hz), so the start does not wait up to a quarter cycle for
// the signal to swing out; |y| for unfiltered samples. A start that leaves fewer than
// max(64, the filter's length + 12 decimated samples) falls back to record.base: the fit then
// finds whatever there is, or nothing.
std::size_t decay_start(const UniformRecord& record, const Band& band,
                        const IdentifyOptions& options);

// The samples the estimators see (stage 7), made again whenever the window's start moves.
struct FitSamples {
  // The window starts at grid sample `skip` of the record, at time t0 [s] (τ = 0), and covers
  // the input samples [start, end).
  std::size_t skip = 0;
  double t0 = 0.0;
  std::size_t start = 0, end = 0;
  // The decimated samples, offset removed, at τ relative to t0 [s]; `fitted` is the same, or
  // the input samples at their own stamps when nothing is filtered and the stamps are not
  // uniform (the nonlinear fit then uses the stamps).
  Samples grid, fitted;
  // Below this the residual variance cannot be: quantisation noise through the filter, and a
  // 120 dB dynamic range.
  double noise_floor_var = 0.0;
};

// Stage 7. The samples of the window from grid sample `skip` of the record to its end, through
// `dec`, with the record's offset removed; `quantum` is the quantisation step.
FitSamples fit_samples(const TimeAxis& t, std::span<const double> x, const UniformRecord& record,
                       const Decimator& dec, std::size_t skip, double quantum);

// How far before the window's start the fitted model still explains the record: blocks of a
// quarter period are added backwards while both tests of Consistency pass over them (the mean
// over the last whole period, the window's own first samples included). Returns the number of
// input samples the start moves back, a multiple of the decimation factor, never below
// `earliest`.
std::size_t extend_back(std::span<const double> u0, std::size_t skip, std::size_t earliest,
                        const Decimator& dec, double offset0, const ModelFit& fit, double rate,
                        double noise_correction);

// How many whole periods at the window's start the model does not explain by its mean (a
// settling motion, the tail of the move): the start moves past them, at most a quarter of the
// window. Returns the number of input samples, a multiple of the decimation factor.
std::size_t trim_front(const Samples& fitted, const ModelFit& fit, std::size_t factor,
                       double noise_correction);

// The window's end: where the last decaying component of `fit` meets the noise floor in its
// own band (noise_floor_ratio times component_floor() of floor_std), at τ_cut = ln(A / floor)
// / σ. (Against the per-sample floor it would end far too early at low SNR: what lies beyond a
// cut at x = σ t_cut is a fixed fraction e^{−2x}(1 + 2x + 2x²) of the information about the
// damping, whatever the noise.) Cuts s.fitted and s.grid after τ_cut and moves s.end to the
// input sample there (the filter's delay `dec` included, at the record's `rate`); returns
// false, leaving s as it is, when no component decays or the cut would keep all the samples,
// more than 90 % of them, or fewer than max(24, 12 per component).
bool end_window(FitSamples& s, const ModelFit& fit, double floor_std, double noise_floor_ratio,
                const TimeAxis& t, const Decimator& dec, double rate);

// What stage 8 estimated: the fit of the final window and how it got there.
struct Estimate {
  ModelFit fit;
  // Matrix Pencil order, seeds of nls, or twice the lines a peak method read.
  std::size_t order = 0;
  // Noise floor of the fitted samples: the median of the residual's periodogram, at least the
  // FitSamples' floor. Unlike the residual variance it ignores what the model misses near the
  // modes (a mode drifting with its amplitude leaves narrow-band residue there).
  double floor_std = 0.0;
  // Why the peak methods could not read a line; their readings [Hz] (negative: significant).
  std::string peak_note;
  std::vector<double> peak_candidates;
  // A transient was cut from the window's start (trim_front, model-based methods).
  bool transient = false;
};

// Stage 8, one pass of the estimator on the window's samples (significance `threshold`,
// `record_s` the record's duration from its stretch's start): auto seeds the nonlinear fit
// with the Matrix Pencil (pencil of 64; the periodogram's peaks if it finds none) on its first
// pass and refines the previous fit after; matrix-pencil estimates afresh on every pass
// (pencil of 160, linear amplitudes); nls seeds from the periodogram's peaks on its first
// pass; all three prune what is not significant (fit_and_prune). The peak methods read the
// lines one at a time (peak_method_modes). Updates e.fit, e.order and the peak readings.
void estimate_pass(const FitSamples& s, const Band& band, const IdentifyOptions& options, int pass,
                   double threshold, double record_s, Estimate& e);

// After the first pass of auto and nls: a line the seeds missed (a weaker mode next to a
// stronger one, masked in the spectrum of the record) stands out in the residual's. Lines
// seeded there (not next to a fitted line) are refitted with the rest, and the refit replaces
// `fit` if it holds more lines, none within 5 % of another, at a lower residual.
void add_missed_lines(const FitSamples& s, IdentifyMethod method, double threshold, double record_s,
                      ModelFit& fit);

// Stage 8. Estimates the modes of the window (estimate_pass, add_missed_lines), then, without
// options.start_s, on uniform samples: moves the start past what the model does not explain
// (trim_front, once; for the model-based methods a transient, which record.earliest then keeps
// the start after) or back as far as it explains the record (extend_back, once), and ends the
// window where the envelope meets the noise floor (end_window), refitting after every move, at
// most five passes. Returns false when the window holds fewer than 12 samples to fit (s.start
// and s.end say which).
bool estimate(const TimeAxis& t, std::span<const double> x, UniformRecord& record, const Band& band,
              const IdentifyOptions& options, double quantum, FitSamples& s, Estimate& e);

// The estimate's statistics in `result`: model order, iterations (auto and nls), convergence,
// samples fitted, the window (segment), the offset, the noise per input sample, misfit and
// R². Fills e.fit.covariance from the fitted samples when the estimator left it empty.
void fit_statistics(const TimeAxis& t, const UniformRecord& record, const FitSamples& s,
                    const Decimator& dec, IdentifyMethod method, Estimate& e,
                    IdentifyResult& result);

// The modes stage 9 found, the oscillations that do not decay, and whether an oscillation
// spans fewer than two (but at least one) cycles.
struct Outcome {
  std::vector<IdentifiedMode> modes;
  std::vector<IdentifiedMode> persistent;
  bool too_few_cycles = false;
};

// Stage 9. The fitted components as modes (amplitude and phase referred back through the
// filter `band.decimator`, noise_std the input's noise): in the band, at least two cycles
// above the noise, decaying significantly (ζ above 3 standard deviations, against the noise
// alone: drift says nothing about whether a line decays) and measurably (2 % of the amplitude
// lost over the window); the others persistent. The spread of each mode over the window joins
// its standard deviations (drift_of; for matrix-pencil its distance from the least-squares fit,
// after a transient the change when the window starts a period later). One mode per resonance;
// the N = options.modes most important by displacement, the largest flagged dominant; both
// lists by frequency.
Outcome classify(const FitSamples& s, const Estimate& e, const Band& band,
                 const IdentifyOptions& options, double noise_std);

}  // namespace settle::detail
