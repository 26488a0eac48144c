#pragma once
// Private pieces of identify.cpp shared between its source files: the internal model, the
// estimators and the signal processing. Not installed, not part of the API.

#include <Eigen/Dense>
#include <complex>
#include <cstddef>
#include <span>
#include <vector>

namespace settle::detail {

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

}  // namespace settle::detail
