// Identification pipeline: data checks, window, pre-processing, estimator dispatch, mode
// classification; stop detection, three-axis projection and the Cramér–Rao bound.

#include "settle/identify.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <optional>

#include "identify_detail.hpp"
#include "settle/error.hpp"

namespace settle {

namespace {

using detail::Component;
using detail::Decimator;
using detail::ModelFit;
using detail::Samples;

constexpr double kPi = std::numbers::pi;

std::string fmt(double v) {
  return format_number(v);
}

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

void check_series(std::span<const double> time_s, std::span<const double> values,
                  std::string_view what) {
  if (values.size() != time_s.size()) {
    throw InvalidData(std::string(what) + " has " + std::to_string(values.size()) +
                      " samples but the time has " + std::to_string(time_s.size()));
  }
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      throw InvalidData(std::string(what) + " sample " + std::to_string(i) + " is " +
                        fmt(values[i]) + "; every sample must be finite");
    }
  }
}

void check_time(std::span<const double> time_s) {
  for (std::size_t i = 0; i < time_s.size(); ++i) {
    if (!std::isfinite(time_s[i])) {
      throw InvalidData("time sample " + std::to_string(i) + " is " + fmt(time_s[i]) +
                        "; time must be finite");
    }
    if (i > 0 && !(time_s[i] > time_s[i - 1])) {
      throw InvalidData("time does not increase at sample " + std::to_string(i) + ": " +
                        fmt(time_s[i]) + " s after " + fmt(time_s[i - 1]) + " s");
    }
  }
}

double median_of(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Median of at most 4097 evenly spread samples: as robust as the full median for an offset
// or a typical interval, without sorting a 26.667 kHz record.
double sampled_median(std::span<const double> x) {
  const std::size_t count = std::min<std::size_t>(x.size(), 4097);
  std::vector<double> v(count);
  for (std::size_t i = 0; i < count; ++i)
    v[i] = x[count > 1 ? i * (x.size() - 1) / (count - 1) : 0];
  return median_of(std::move(v));
}

// Median of the intervals between the stamps of [begin, end), from at most 4097 of them.
double median_interval(const TimeAxis& t, std::size_t begin, std::size_t end) {
  if (!t.stamped()) return t[1] - t[0];
  const std::size_t gaps = end - begin - 1;
  const std::size_t count = std::min<std::size_t>(gaps, 4097);
  std::vector<double> v(count);
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t k = begin + (count > 1 ? i * (gaps - 1) / (count - 1) : 0);
    v[i] = t[k + 1] - t[k];
  }
  return median_of(std::move(v));
}

// Quantisation step of the samples: the smallest non-zero step between neighbours, or an
// integer fraction of it, when every value is an integer multiple of it from the first
// (within 1 %); 0 when the values are not quantised.
double detect_quantum(std::span<const double> record) {
  // The converter's step shows in any stretch of the record: 8192 samples are plenty.
  const std::span<const double> x = record.first(std::min<std::size_t>(record.size(), 8192));
  double step = std::numeric_limits<double>::infinity();
  double scale = 0.0;
  for (std::size_t i = 0; i + 1 < x.size(); ++i) {
    const double d = std::abs(x[i + 1] - x[i]);
    if (d > 0.0) step = std::min(step, d);
    scale = std::max(scale, std::abs(x[i]));
  }
  if (!std::isfinite(step) || step < 1e-12 * scale) return 0.0;
  const std::size_t probes = std::min<std::size_t>(x.size(), 256);
  for (int divisor = 1; divisor <= 4; ++divisor) {
    const double q = step / divisor;
    bool all = true;
    for (std::size_t p = 0; p < probes && all; ++p) {
      const std::size_t i = p * (x.size() - 1) / std::max<std::size_t>(1, probes - 1);
      const double r = (x[i] - x[0]) / q;
      all = std::abs(r - std::round(r)) < 0.01;
    }
    if (all) return q;
  }
  return 0.0;
}

// Indices of clipped samples: at or beyond the sensor range if it is known; otherwise runs
// of equal samples at the record's maximum or minimum that a free decay would not produce.
// Unquantised, a decay never repeats its extreme exactly, so two equal samples are a clip.
// Quantised (step `quantum` > 0), the top of an oversampled peak repeats its code for many
// samples, so a clip needs at least three, entered or left by a step of at least 5 % of the
// largest deviation from the median (a saturated converter is driven into its rail; a peak
// creeps up to its top one code at a time).
std::vector<std::size_t> clipped_samples(std::span<const double> x, double sensor_range,
                                         double quantum) {
  std::vector<std::size_t> out;
  if (x.empty()) return out;
  if (sensor_range > 0.0) {
    for (std::size_t i = 0; i < x.size(); ++i)
      if (std::abs(x[i]) >= sensor_range * (1.0 - 1e-9)) out.push_back(i);
    return out;
  }
  // Plain iterators, not a structured binding: clang 14 cannot capture one in the lambdas below.
  const auto extremes = std::minmax_element(x.begin(), x.end());
  const auto lo = extremes.first, hi = extremes.second;
  if (*lo == *hi) return out;
  const double mid = sampled_median(x);
  const double steep = 0.05 * std::max(*hi - mid, mid - *lo);
  const std::size_t min_run = quantum > 0.0 ? 3 : 2;
  for (std::size_t i = 0; i < x.size();) {
    if (x[i] != *lo && x[i] != *hi) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < x.size() && x[j + 1] == x[i]) ++j;
    const std::size_t run = j - i + 1;
    const bool at_extreme = x[i] == *lo || x[i] == *hi;
    const bool entered = i > 0 && std::abs(x[i] - x[i - 1]) >= steep;
    const bool left = j + 1 < x.size() && std::abs(x[j + 1] - x[j]) >= steep;
    if (at_extreme && run >= min_run && (quantum == 0.0 || entered || left))
      for (std::size_t k = i; k <= j; ++k) out.push_back(k);
    i = j + 1;
  }
  // Once a rail is known, every sample on it is clipped, however briefly the signal touched
  // it: the last clipped peak of a decay barely reaches the rail, for a sample or two.
  if (!out.empty()) {
    const bool top =
        std::any_of(out.begin(), out.end(), [&](std::size_t k) { return x[k] == *hi; });
    const bool bottom =
        std::any_of(out.begin(), out.end(), [&](std::size_t k) { return x[k] == *lo; });
    out.clear();
    for (std::size_t k = 0; k < x.size(); ++k)
      if ((top && x[k] == *hi) || (bottom && x[k] == *lo)) out.push_back(k);
  }
  // An isolated extreme: the largest deviation from the median, both neighbours below half
  // of it and beyond 8 robust standard deviations (1.4826 × MAD) of the record. A
  // band-limited signal cannot do that, nor can Gaussian noise; a converter hitting its rail
  // during an impact does (the measured cantilever releases show exactly this).
  if (out.empty() && x.size() >= 3) {
    const std::size_t k = std::abs(*hi - mid) >= std::abs(*lo - mid)
                              ? static_cast<std::size_t>(hi - x.begin())
                              : static_cast<std::size_t>(lo - x.begin());
    const double dev = std::abs(x[k] - mid);
    const std::size_t count = std::min<std::size_t>(x.size(), 4097);
    std::vector<double> spread(count);
    for (std::size_t i = 0; i < count; ++i)
      spread[i] = std::abs(x[count > 1 ? i * (x.size() - 1) / (count - 1) : 0] - mid);
    const double robust_std = 1.4826 * median_of(std::move(spread));
    const bool left = k == 0 || std::abs(x[k - 1] - mid) < 0.5 * dev;
    const bool right = k + 1 == x.size() || std::abs(x[k + 1] - mid) < 0.5 * dev;
    if (left && right && dev > 8.0 * robust_std) out.push_back(k);
  }
  return out;
}

// Cubic Lagrange interpolation through the four neighbouring stamps (exact for cubics, so
// its error at the rates a free decay is recorded at is far below the noise).
std::vector<double> resample(std::span<const double> t, std::span<const double> x, double t0,
                             double dt, std::size_t count) {
  std::vector<double> out(count);
  std::size_t j = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const double tk = t0 + static_cast<double>(k) * dt;
    while (j + 2 < t.size() && t[j + 1] <= tk) ++j;
    const std::size_t first = j == 0 ? 0 : std::min(j - 1, t.size() >= 4 ? t.size() - 4 : 0);
    const std::size_t last = std::min(first + 4, t.size());
    double v = 0.0;
    for (std::size_t a = first; a < last; ++a) {
      double w = 1.0;
      for (std::size_t b = first; b < last; ++b)
        if (b != a) w *= (tk - t[b]) / (t[a] - t[b]);
      v += w * x[a];
    }
    out[k] = v;
  }
  return out;
}

// A component, its 4 × 4 covariance block (σ, ω, a, b) and the complex filter gain at its
// pole, as an IdentifiedMode (amplitude and phase referred back to the unfiltered signal).
IdentifiedMode to_mode(const Component& c, const Eigen::Matrix4d& cov, std::complex<double> gain,
                       double noise_std) {
  IdentifiedMode m;
  const double wn = std::hypot(c.sigma, c.omega);
  m.frequency_hz = wn / (2.0 * kPi);
  m.damping_ratio = c.sigma / wn;
  const std::complex<double> fitted(c.a, -c.b);
  const std::complex<double> amp = fitted / gain;
  m.amplitude = std::abs(amp);
  m.phase_rad = std::arg(amp);
  // Delta method: var(g(θ)) = ∇gᵀ Σ ∇g over the (σ, ω) or (a, b) pair the quantity depends
  // on (an infinite variance elsewhere in Σ must not turn into 0 · ∞).
  const auto spread = [&](int i, double gi, int j, double gj) {
    const double v = gi * gi * cov(i, i) + 2.0 * gi * gj * cov(i, j) + gj * gj * cov(j, j);
    return std::isnan(v) ? std::numeric_limits<double>::infinity() : std::sqrt(std::max(0.0, v));
  };
  const double af = std::max(std::abs(fitted), 1e-300);
  m.frequency_std_hz = spread(0, c.sigma / wn / (2.0 * kPi), 1, c.omega / wn / (2.0 * kPi));
  m.damping_std =
      spread(0, c.omega * c.omega / (wn * wn * wn), 1, -c.sigma * c.omega / (wn * wn * wn));
  m.amplitude_std = spread(2, c.a / af / std::abs(gain), 3, c.b / af / std::abs(gain));
  m.snr_db = noise_std > 0.0
                 ? 10.0 * std::log10(m.amplitude * m.amplitude / (2.0 * noise_std * noise_std))
                 : std::numeric_limits<double>::infinity();
  return m;
}

Eigen::Matrix4d block_of(const Eigen::MatrixXd& cov, std::size_t k) {
  if (cov.size() == 0) return Eigen::Matrix4d::Constant(std::numeric_limits<double>::infinity());
  return cov.block<4, 4>(1 + 4 * static_cast<Eigen::Index>(k),
                         1 + 4 * static_cast<Eigen::Index>(k));
}

// Two components belong to one resonance when their poles λ = −σ + iω are closer than the
// narrower line's half-power width (σ in ω) on either side, or than half the Rayleigh
// resolution π/T. A measured mode whose frequency and damping drift with amplitude (every
// real structure's does) is otherwise fitted as a cluster of close components; one mode per
// resonance, with the parameters that explain the decay best, is what a shaper needs.
// Comparing poles, not frequencies alone, keeps a short transient (σ a hundred times larger)
// at the same frequency apart from the mode.
bool same_resonance(const Component& a, const Component& b, double duration) {
  return std::hypot(a.omega - b.omega, a.sigma - b.sigma) <
         2.0 * std::max(std::min(a.sigma, b.sigma), 0.0) + kPi / duration;
}

// At most this many components enter the nonlinear fit.
constexpr std::size_t kMaxComponents = 10;

// Undamped natural frequency [Hz] of a component.
double natural_hz(const Component& c) {
  return std::hypot(c.sigma, c.omega) / (2.0 * kPi);
}

// The strongest component of every resonance, at most kMaxComponents: those in the band
// [lo, hi] Hz first (they are what is asked for), then the others (what they must be told
// apart from), strongest first within each group.
std::vector<Component> one_per_resonance(const Samples& s, const std::vector<Component>& comps,
                                         double lo_hz, double hi_hz) {
  const double duration = s.tau.back() - s.tau.front();
  struct Ranked {
    bool in_band;
    double energy;
    Component c;
  };
  std::vector<Ranked> ranked;
  for (const Component& c : comps) {
    const double f = natural_hz(c);
    ranked.push_back({f >= lo_hz && f <= hi_hz, detail::component_energy(s, c), c});
  }
  std::sort(ranked.begin(), ranked.end(), [](const Ranked& a, const Ranked& b) {
    return a.in_band != b.in_band ? a.in_band : a.energy > b.energy;
  });
  std::vector<Component> keep;
  for (const Ranked& r : ranked) {
    if (keep.size() >= kMaxComponents) break;
    if (std::none_of(keep.begin(), keep.end(),
                     [&](const Component& k) { return same_resonance(k, r.c, duration); }))
      keep.push_back(r.c);
  }
  return keep;
}

// The fit stage shared by auto, nls and matrix-pencil: fit, then drop components that are
// not significant (energy below `threshold` times the noise variance), are unphysical
// (frequency outside (0, Nyquist), growing fast) or duplicated, and refit until none is.
ModelFit fit_and_prune(const Samples& s, std::vector<Component> comps, double offset,
                       bool nonlinear, double threshold, double noise_floor_var) {
  ModelFit fit;
  const double duration = s.tau.back() - s.tau.front();
  const double nyquist = kPi * s.rate_hz;
  // Iterations per nonlinear pass: a pass that ends with components pruned is restarted
  // without them, so spending the full budget on it would be wasted.
  constexpr std::size_t kPassIterations = 30, kTotalIterations = 120;
  std::size_t spent = 0;
  bool linear_done = false;
  for (int pass = 0; pass < 40; ++pass) {
    // A component must leave degrees of freedom: at most (N − 1) / 6 of them.
    while (!comps.empty() && 1 + 6 * comps.size() > s.size()) comps.pop_back();
    if (comps.empty()) {
      double mean = 0.0;
      for (double v : s.y) mean += v;
      mean /= static_cast<double>(s.size());
      fit = {};
      fit.offset = mean;
      for (double v : s.y) fit.rss += (v - mean) * (v - mean);
      fit.noise_var =
          std::max(fit.rss / std::max(1.0, static_cast<double>(s.size()) - 1.0), noise_floor_var);
      return fit;
    }
    // The first pass is linear (amplitudes at the seeds' poles): it prunes the seeds that are
    // noise before any nonlinear iteration is spent on them.
    if (nonlinear && linear_done) {
      fit = detail::nonlinear_fit(s, comps, offset, kPassIterations);
      spent += fit.iterations;
    } else {
      fit = {};
      fit.components = comps;
      if (!detail::solve_amplitudes(s, fit.components, fit.offset, fit.rss)) {
        comps.pop_back();
        continue;
      }
      const double dof = static_cast<double>(s.size()) - static_cast<double>(1 + 4 * comps.size());
      fit.noise_var = fit.rss / std::max(1.0, dof);
    }
    fit.noise_var = std::max(fit.noise_var, noise_floor_var);
    // Strongest first, so that of two components of one resonance (often a pair cancelling
    // each other) the weaker one goes.
    std::vector<std::pair<double, Component>> ranked;
    for (const Component& c : fit.components)
      ranked.emplace_back(detail::component_energy(s, c), c);
    std::sort(ranked.begin(), ranked.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    std::vector<Component> keep;
    for (const auto& [energy, c] : ranked) {
      const bool physical = std::isfinite(c.sigma) && std::isfinite(c.omega) &&
                            std::isfinite(c.a) && std::isfinite(c.b) && c.omega > 0.0 &&
                            c.omega < 0.98 * nyquist && c.sigma * duration > -3.0;
      if (!physical || !(energy >= threshold * fit.noise_var)) continue;
      if (std::none_of(keep.begin(), keep.end(), [&, &cc = c](const Component& k) {
            return same_resonance(k, cc, duration);
          }))
        keep.push_back(c);
    }
    const bool pruned = keep.size() != fit.components.size();
    const bool was_linear = !nonlinear || !linear_done;
    linear_done = true;
    if (!pruned && !nonlinear) break;
    if (!pruned && !was_linear && (fit.converged || spent >= kTotalIterations)) break;
    comps = pruned ? keep : fit.components;
    offset = fit.offset;
  }
  return fit;
}

// Amplitudes of the seeds by linear least squares, then one seed per resonance. When the
// seeds are too many for the samples or degenerate, the amplitudes come from each seed alone.
void seed_amplitudes(const Samples& s, std::vector<Component>& seeds, double& offset, double lo_hz,
                     double hi_hz) {
  double rss = 0.0;
  if (!detail::solve_amplitudes(s, seeds, offset, rss)) {
    for (Component& c : seeds) {
      std::vector<Component> one{c};
      double o = 0.0;
      if (detail::solve_amplitudes(s, one, o, rss)) c = one.front();
    }
    double mean = 0.0;
    for (double v : s.y) mean += v;
    offset = mean / static_cast<double>(s.size());
  }
  seeds = one_per_resonance(s, seeds, lo_hz, hi_hz);
}

struct Outcome {
  std::vector<IdentifiedMode> modes;
  std::vector<IdentifiedMode> persistent;
  bool too_few_cycles = false;
};

}  // namespace

std::string_view to_string(IdentifyMethod method) {
  switch (method) {
    case IdentifyMethod::automatic:
      return "auto";
    case IdentifyMethod::matrix_pencil:
      return "matrix-pencil";
    case IdentifyMethod::log_decrement:
      return "log-decrement";
    case IdentifyMethod::two_peak:
      return "two-peak";
    case IdentifyMethod::nls:
      return "nls";
  }
  return "?";
}

IdentifyMethod parse_identify_method(std::string_view name) {
  for (IdentifyMethod m : kAllIdentifyMethods)
    if (to_string(m) == name) return m;
  std::string known;
  for (IdentifyMethod m : kAllIdentifyMethods)
    known += (known.empty() ? "" : ", ") + std::string(to_string(m));
  throw InvalidArgument("unknown identification method '" + std::string(name) +
                        "' (known: " + known + ")");
}

std::string_view to_string(IdentifyStatus status) {
  switch (status) {
    case IdentifyStatus::ok:
      return "ok";
    case IdentifyStatus::no_signal:
      return "no-signal";
    case IdentifyStatus::no_decaying_mode:
      return "no-decaying-mode";
    case IdentifyStatus::too_few_cycles:
      return "too-few-cycles";
  }
  return "?";
}

Mode IdentifiedMode::mode() const {
  Mode m{frequency_hz, damping_ratio};
  m.validate("identified mode");
  return m;
}

std::string IdentifiedMode::to_string() const {
  return "IdentifiedMode{" + fmt(frequency_hz) + ", " + fmt(damping_ratio) + ", " + fmt(amplitude) +
         ", " + fmt(phase_rad) + ", " + fmt(frequency_std_hz) + ", " + fmt(damping_std) + ", " +
         fmt(amplitude_std) + ", " + fmt(snr_db) + ", " + fmt(displacement_amplitude) + ", " +
         (dominant ? "true" : "false") + "}";
}

const IdentifiedMode* IdentifyResult::dominant() const {
  for (const IdentifiedMode& m : modes)
    if (m.dominant) return &m;
  return nullptr;
}

std::string Segment::to_string() const {
  return "Segment{" + fmt(start_s) + ", " + fmt(end_s) + ", " + std::to_string(begin) + ", " +
         std::to_string(end) + "}";
}

std::string Stop::to_string() const {
  return "Stop{" + std::to_string(index) + ", " + fmt(time_s) + ", " + std::to_string(end_index) +
         ", " + fmt(end_s) + "}";
}

void IdentifyOptions::validate() const {
  if (modes > 32)
    throw InvalidArgument("number of modes " + std::to_string(modes) + " must be in [0, 32]");
  if (band_hz) {
    if (!std::isfinite(band_hz->low) || !std::isfinite(band_hz->high) || band_hz->low < 0.0 ||
        !(band_hz->high > band_hz->low)) {
      throw InvalidArgument("identification band " + fmt(band_hz->low) + ":" + fmt(band_hz->high) +
                            " Hz must satisfy 0 <= LO < HI, finite");
    }
  }
  if (start_s && !std::isfinite(*start_s))
    throw InvalidArgument("window start " + fmt(*start_s) + " s must be finite");
  if (end_s && !std::isfinite(*end_s))
    throw InvalidArgument("window end " + fmt(*end_s) + " s must be finite");
  if (start_s && end_s && !(*end_s > *start_s)) {
    throw InvalidArgument("window end " + fmt(*end_s) + " s must come after its start " +
                          fmt(*start_s) + " s");
  }
  if (!std::isfinite(sensor_range) || sensor_range < 0.0)
    throw InvalidArgument("sensor range " + fmt(sensor_range) +
                          " must be finite and >= 0 (0 = detect)");
  if (!std::isfinite(quantum) || quantum < 0.0)
    throw InvalidArgument("quantisation step " + fmt(quantum) +
                          " must be finite and >= 0 (0 = detect)");
  if (!(samples_per_cycle >= 8.0 && samples_per_cycle <= 40.0))
    throw InvalidArgument("samples per cycle " + fmt(samples_per_cycle) + " must be in [8, 40]");
  if (!(noise_floor_ratio > 0.0 && noise_floor_ratio <= 100.0))
    throw InvalidArgument("noise floor ratio " + fmt(noise_floor_ratio) + " must be in (0, 100]");
}

void StopOptions::validate() const {
  if (!(speed_threshold_rad_s > 0.0) || !std::isfinite(speed_threshold_rad_s))
    throw InvalidArgument("stop speed threshold " + fmt(speed_threshold_rad_s) +
                          " rad/s must be finite and > 0");
  if (!(min_rest_s >= 0.0) || !std::isfinite(min_rest_s))
    throw InvalidArgument("minimum rest " + fmt(min_rest_s) + " s must be finite and >= 0");
}

namespace {

// The noise floor a decaying component is compared with: the white noise of the fitted
// samples (standard deviation floor_std at rate_hz) within the component's own bandwidth,
// max(σ/π, 1/T) Hz: what an envelope detector tuned to it sees.
double component_floor(const Component& c, double floor_std, double window_s, double rate_hz) {
  const double bandwidth_hz = std::max(c.sigma / kPi, 1.0 / window_s);
  return floor_std * std::sqrt(std::min(1.0, 2.0 * bandwidth_hz / rate_hz));
}

// ---- the start of the free decay ------------------------------------------------------------

// The stretch of a record that is free decay, between the motions before and after it.
struct DecayRegion {
  std::size_t begin = 0;     // first sample of the quiet stretch
  std::size_t end = 0;       // one past its last
  std::size_t earliest = 0;  // the motion may have ended this early (the detector's reach)
};

// A robot's motion shows in its accelerometer as a slowly varying rigid-body acceleration
// on which the vibration rides, while a free decay oscillates about a constant (gravity).
// The motion is what a running mean over one period of the lowest resonance f_low leaves: two
// boxcars of one period (a triangle; response sinc²(f / f_low)) null that resonance and pass
// any mode above it at no more than 4.7 % of its amplitude, while a motion slower than a third
// of it passes at 74 % or more. Where the mean stays within max(5 noise std, 8 % of the largest
// vibration) of its level at the end of the record, the arm is at rest; of the quiet stretches
// at least two periods long, the decay is the last one of at least eight periods that starts
// vibrating with at least a quarter of the energy of the liveliest (a rest before the move
// holds only noise; a cruise between two ramps rings too, but the stop is what comes last).
// Empty when the record is too short for f_low or nothing is quiet.
std::optional<DecayRegion> quiet_stretch(std::span<const double> u, double rate, double f_low) {
  const DecayRegion whole{0, u.size(), 0};
  const auto block = static_cast<std::size_t>(std::max(1.0, std::floor(rate / (32.0 * f_low))));
  const double rate_b = rate / static_cast<double>(block);
  const std::size_t n = u.size() / block;
  const auto period = static_cast<std::size_t>(std::max(2.0, std::round(rate_b / f_low)));
  if (n < 6 * period) return std::nullopt;
  std::vector<double> ub(n);
  for (std::size_t j = 0; j < n; ++j) {
    double s = 0.0;
    for (std::size_t k = 0; k < block; ++k) s += u[j * block + k];
    ub[j] = s / static_cast<double>(block);
  }
  // Two running means by sliding sums; m[c] is centred on sample c, for c in [lo, hi].
  const std::size_t len = period;
  const auto inv = 1.0 / static_cast<double>(len);
  std::vector<double> b1(n - len + 1), m(n, 0.0);
  double acc = 0.0;
  for (std::size_t j = 0; j < len; ++j) acc += ub[j];
  for (std::size_t j = 0;; ++j) {
    b1[j] = acc * inv;
    if (j + len >= n) break;
    acc += ub[j + len] - ub[j];
  }
  acc = 0.0;
  for (std::size_t j = 0; j < len; ++j) acc += b1[j];
  for (std::size_t j = 0;; ++j) {
    m[j + len - 1] = acc * inv;
    if (j + len >= b1.size()) break;
    acc += b1[j + len] - b1[j];
  }
  const std::size_t lo = len - 1, hi = n - len;
  const double level =
      median_of(std::vector<double>(m.begin() + static_cast<std::ptrdiff_t>(lo + 2 * (hi - lo) / 3),
                                    m.begin() + static_cast<std::ptrdiff_t>(hi + 1)));
  // White noise through the triangle of 2L − 1 taps: Σk² ≈ 2 / (3L).
  const double sigma_m =
      detail::periodogram_noise_std(ub) * std::sqrt(2.0 / (3.0 * static_cast<double>(len)));
  double vibration = 0.0;
  for (std::size_t c = lo; c <= hi; ++c) vibration = std::max(vibration, std::abs(ub[c] - m[c]));
  const double threshold = std::max(5.0 * sigma_m, 0.08 * vibration);
  struct Run {
    std::size_t begin, end;
  };
  std::vector<Run> runs;
  for (std::size_t c = lo; c <= hi;) {
    if (std::abs(m[c] - level) > threshold) {
      ++c;
      continue;
    }
    std::size_t e = c;
    while (e <= hi && std::abs(m[e] - level) <= threshold) ++e;
    // A stretch reaching an edge of the valid range reaches the record's end: nothing there
    // says that the arm moved.
    const Run r{c == lo ? 0 : c, e > hi ? n : e};
    if (r.end - r.begin >= 2 * len) runs.push_back(r);
    c = e;
  }
  if (runs.empty()) return std::nullopt;
  if (runs.size() == 1 && runs[0].begin == 0 && runs[0].end == n) return whole;
  std::vector<double> energy(runs.size(), 0.0);
  for (std::size_t i = 0; i < runs.size(); ++i) {
    for (std::size_t c = runs[i].begin; c < std::min(runs[i].end, runs[i].begin + 4 * len); ++c) {
      const double v = ub[c] - (c >= lo && c <= hi ? m[c] : level);
      energy[i] += v * v;
    }
  }
  const double most = *std::max_element(energy.begin(), energy.end());
  const Run* best = nullptr;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    // The last one long enough to identify a mode in (eight periods), or the liveliest.
    if (energy[i] >= 0.25 * most && (runs[i].end - runs[i].begin >= 8 * len || !best))
      best = &runs[i];
  }
  DecayRegion out;
  out.begin = best->begin * block;
  out.end = best->end == n ? u.size() : best->end * block;
  out.earliest = (best->begin - std::min(best->begin, len)) * block;
  return out;
}

// The free decay between motions (quiet_stretch), for the lowest resonance of the record. Its
// candidates are the narrow spectral peaks (half-power width below half the frequency; a
// motion's spectrum is a broad lump) of the record and of its first difference (in which a
// motion is suppressed by its frequency against the modes), lowest first; the sidelobes and
// fringes of a move's spectrum can be narrow too, so a candidate is taken only when the
// stretch it finds holds it: a resonance rings on after the motion, a fringe of the motion
// does not.
DecayRegion find_decay_region(std::span<const double> u, double rate,
                              const std::vector<detail::SpectralPeak>& peaks, double fmin_hz,
                              double fmax_hz, double record_s) {
  const DecayRegion whole{0, u.size(), 0};
  const auto narrow = [](const detail::SpectralPeak& p) {
    return p.width_hz < 0.5 * p.frequency_hz;
  };
  std::vector<double> candidates;
  const auto collect = [&](const std::vector<detail::SpectralPeak>& list) {
    for (const auto& p : list)
      if (narrow(p) && p.frequency_hz >= fmin_hz && p.frequency_hz <= fmax_hz)
        candidates.push_back(p.frequency_hz);
  };
  collect(peaks);
  if (peaks.empty() || !narrow(peaks.front()))
    collect(detail::spectral_peaks(u, rate, 1.5 / record_s, fmax_hz, true));
  std::sort(candidates.begin(), candidates.end());
  candidates.erase(std::unique(candidates.begin(), candidates.end(),
                               [](double a, double b) { return std::abs(a - b) < 0.02 * b; }),
                   candidates.end());
  // Candidates are tried lowest first until one gives a stretch; that stretch's own spectrum
  // then names the next candidate (its lowest narrow peak) until the candidate rings in it.
  std::size_t next = 0;
  double f_low = 0.0;
  for (int step = 0; step < 16; ++step) {
    if (f_low <= 0.0) {
      if (next >= candidates.size()) break;
      f_low = candidates[next++];
    }
    const std::optional<DecayRegion> region = quiet_stretch(u, rate, f_low);
    if (!region) {
      f_low = 0.0;
      continue;
    }
    if (region->begin == 0 && region->end == u.size()) return whole;
    const std::span<const double> stretch = u.subspan(region->begin, region->end - region->begin);
    const double stretch_s = static_cast<double>(stretch.size()) / rate;
    const auto held = detail::spectral_peaks(stretch, rate, 1.5 / stretch_s, fmax_hz);
    double lowest = 0.0;
    for (const auto& p : held) {
      if (p.relative_amplitude < 0.03 || !narrow(p) || p.frequency_hz < fmin_hz) continue;
      if (std::abs(p.frequency_hz - f_low) <= std::max(0.05 * f_low, 2.0 / stretch_s))
        return *region;
      if (p.frequency_hz > f_low && (lowest == 0.0 || p.frequency_hz < lowest))
        lowest = p.frequency_hz;
    }
    f_low = lowest;  // 0: back to the next candidate of the record
  }
  return whole;
}

// Wilson–Hilferty approximation of the upper quantile of χ² with k degrees of freedom at
// standard normal deviate z (3.09: 0.1 %; 2.33: 1 %); within 1 % of the exact one for k ≥ 2.
double chi2_quantile(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3.0);
}

// The residual of the model at grid sample j (j < 0: before the window's start), formed from
// the raw samples with the window's filter and phase.
double residual_at(std::span<const double> u0, std::size_t skip, std::ptrdiff_t j,
                   const Decimator& dec, double offset0, const ModelFit& fit, double rate) {
  const std::ptrdiff_t begin =
      static_cast<std::ptrdiff_t>(skip) + j * static_cast<std::ptrdiff_t>(dec.factor);
  double y = 0.0;
  for (std::size_t m = 0; m < dec.taps.size(); ++m)
    y += dec.taps[m] * u0[static_cast<std::size_t>(begin) + m];
  const double tau = (static_cast<double>(dec.delay()) +
                      static_cast<double>(j * static_cast<std::ptrdiff_t>(dec.factor))) /
                     rate;
  double model = fit.offset;
  for (const Component& c : fit.components)
    model +=
        std::exp(-c.sigma * tau) * (c.a * std::cos(c.omega * tau) + c.b * std::sin(c.omega * tau));
  return y - offset0 - model;
}

// Two tests of whether the model explains a stretch of residuals: their power over a quarter
// period of the slowest oscillation against the fit's residual variance (0.1 % χ² point), and
// their mean over a whole period against its standard deviation (4 σ; the noise's density
// near DC is noise_correction times its variance). A misfit of the modes themselves (a mode
// drifting with amplitude) is oscillatory and averages out of the mean; a motion, a servo's
// exponential settling, an impact does not.
struct Consistency {
  std::size_t block = 3, period = 3;
  double chi2_limit = 0.0, var = 0.0, mean_var = 0.0;
  Consistency(const ModelFit& fit, double grid_rate, double noise_correction) {
    double omega_min = std::numeric_limits<double>::infinity();
    for (const Component& c : fit.components) omega_min = std::min(omega_min, c.omega);
    block = static_cast<std::size_t>(
        std::clamp(std::ceil(0.5 * kPi * grid_rate / omega_min), 3.0, 1e6));
    period =
        std::max(block, static_cast<std::size_t>(std::round(2.0 * kPi * grid_rate / omega_min)));
    chi2_limit = chi2_quantile(static_cast<double>(block), 3.09);
    var = fit.noise_var;
    mean_var = fit.noise_var * noise_correction / static_cast<double>(period);
  }
  [[nodiscard]] bool power_ok(std::span<const double> r) const {
    double q = 0.0;
    for (double v : r) q += v * v / var;
    return q <= chi2_limit;
  }
  [[nodiscard]] bool mean_ok(std::span<const double> r) const {
    double m = 0.0;
    for (double v : r) m += v;
    m /= static_cast<double>(r.size());
    return m * m <= 16.0 * mean_var;
  }
};

// How far before the window's start the fitted model still explains the record: blocks of a
// quarter period are added backwards while both tests of Consistency pass over them (the mean
// over the last whole period, the window's own first samples included). Returns the number of
// input samples the start moves back, a multiple of the decimation factor, never below
// `earliest`.
std::size_t extend_back(std::span<const double> u0, std::size_t skip, std::size_t earliest,
                        const Decimator& dec, double offset0, const ModelFit& fit, double rate,
                        double noise_correction) {
  if (skip <= earliest || fit.components.empty() || !(fit.noise_var > 0.0)) return 0;
  const std::size_t factor = dec.factor;
  const Consistency test(fit, rate / static_cast<double>(factor), noise_correction);
  // Residuals, latest first: the window's first period, then the blocks added before it.
  std::vector<double> res;
  for (std::size_t j = 0; j < test.period; ++j) {
    if (skip + j * factor + dec.taps.size() > u0.size()) return 0;
    res.push_back(residual_at(u0, skip, static_cast<std::ptrdiff_t>(j), dec, offset0, fit, rate));
  }
  std::reverse(res.begin(), res.end());
  std::size_t blocks = 0;
  for (;;) {
    const std::size_t back = (blocks + 1) * test.block * factor;
    if (back > skip - earliest) break;
    std::vector<double> block;
    for (std::size_t k = 1; k <= test.block; ++k) {
      const auto j = -static_cast<std::ptrdiff_t>(blocks * test.block + k);
      block.push_back(residual_at(u0, skip, j, dec, offset0, fit, rate));
    }
    if (!test.power_ok(block)) break;
    res.insert(res.end(), block.begin(), block.end());
    if (!test.mean_ok(std::span<const double>(res).last(test.period))) break;
    ++blocks;
  }
  return blocks * test.block * factor;
}

// How many whole periods at the window's start the model does not explain by its mean (a
// settling motion, the tail of the move): the start moves past them, at most a quarter of the
// window. Returns the number of input samples, a multiple of the decimation factor.
std::size_t trim_front(const Samples& fitted, const ModelFit& fit, std::size_t factor,
                       double noise_correction) {
  if (fit.components.empty() || !(fit.noise_var > 0.0) || !fitted.uniform) return 0;
  const Consistency test(fit, fitted.rate_hz, noise_correction);
  const std::vector<double> r = detail::residuals(fitted, fit.offset, fit.components);
  std::size_t periods = 0;
  while ((periods + 1) * test.period <= r.size() / 4 &&
         !test.mean_ok(std::span<const double>(r).subspan(periods * test.period, test.period)))
    ++periods;
  return periods * test.period * factor;
}

// The components re-referenced to a start `shift_s` earlier: Re(C e^{λτ}) = Re(C' e^{λτ'}),
// τ' = τ + shift, C' = C e^{−λ shift}.
std::vector<Component> shifted(std::vector<Component> comps, double shift_s) {
  for (Component& c : comps) {
    const std::complex<double> lambda(-c.sigma, c.omega);
    const std::complex<double> amp = std::complex<double>(c.a, -c.b) * std::exp(-lambda * shift_s);
    c.a = amp.real();
    c.b = -amp.imag();
  }
  return comps;
}

// ---- uncertainty beyond the noise -----------------------------------------------------------

// Whether a line (angular frequency ω, decay rate σ, energy e) belongs to a stronger one of
// one resonance in what is reported: within the wider line's half-power width plus the
// Rayleigh resolution π/T, or within 5 % in frequency while carrying under a tenth of its
// energy. A drifting real mode is fitted as a cluster of such components (kept in the fit,
// where they explain the decay); to a shaper they are one mode.
bool part_of(double omega, double sigma, double energy, double strong_omega, double strong_sigma,
             double strong_energy, double window_s) {
  const double d = std::abs(omega - strong_omega);
  return d < std::max(sigma, strong_sigma) + kPi / window_s ||
         (d < 0.05 * strong_omega && energy < 0.1 * strong_energy);
}

// Frequency [Hz] and damping ratio of a component with their standard deviations from a 4 × 4
// covariance block over (σ, ω, a, b) (delta method, as to_mode()).
struct PoleEstimate {
  double frequency_hz = 0.0, frequency_std_hz = 0.0, damping = 0.0, damping_std = 0.0;
};
PoleEstimate pole_estimate(const Component& c, const Eigen::Matrix4d& cov) {
  PoleEstimate p;
  const double wn = std::hypot(c.sigma, c.omega);
  p.frequency_hz = wn / (2.0 * kPi);
  p.damping = c.sigma / wn;
  const auto spread = [&](double gs, double gw) {
    const double v = gs * gs * cov(0, 0) + 2.0 * gs * gw * cov(0, 1) + gw * gw * cov(1, 1);
    return std::isfinite(v) ? std::sqrt(std::max(0.0, v)) : std::numeric_limits<double>::infinity();
  };
  p.frequency_std_hz = spread(c.sigma / wn / (2.0 * kPi), c.omega / wn / (2.0 * kPi));
  p.damping_std = spread(c.omega * c.omega / (wn * wn * wn), -c.sigma * c.omega / (wn * wn * wn));
  return p;
}

// Variance of a mode's frequency [Hz²] and damping ratio that the noise does not explain.
struct Drift {
  double frequency_var = 0.0;
  double damping_var = 0.0;
};

// Variance of estimates `x` (with noise variances `v`) about the reported value `x0` beyond
// what their noise explains: 0 unless the scatter's χ² about their weighted mean exceeds its
// 0.01 % point. Beyond it, the mean square distance of the parts from the reported value
// less their noise: how far the mode over the window lies from what is reported. (The
// precision-weighted between-part variance of DerSimonian & Laird 1986, Controlled Clinical
// Trials 7:177, follows the most precise parts and, with four parts of very unequal precision,
// underestimates a drift several-fold; it is the floor.)
double excess_variance(const std::vector<double>& x, const std::vector<double>& v, double x0) {
  if (x.size() < 2) return 0.0;
  // χ² of the scatter about the weighted mean.
  const auto scatter = [&] {
    double sw = 0.0, swx = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      sw += 1.0 / v[i];
      swx += x[i] / v[i];
    }
    double q = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) q += (x[i] - swx / sw) * (x[i] - swx / sw) / v[i];
    return q;
  };
  // χ² 0.01 % points for 1 … 3 degrees of freedom (the approximation is poor below 2): a
  // strict test, so that a constant mode is inflated in one record in several thousand, while
  // the drift of a real structure exceeds it by orders of magnitude.
  const auto critical = [](double dof) {
    return dof < 1.5 ? 15.14 : (dof < 2.5 ? 18.42 : chi2_quantile(dof, 3.72));
  };
  const double q = scatter(), dof = static_cast<double>(x.size() - 1);
  if (q <= critical(dof)) return 0.0;
  double sw = 0.0, sw2 = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sw += 1.0 / v[i];
    sw2 += 1.0 / (v[i] * v[i]);
  }
  double ms = 0.0, vm = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    ms += (x[i] - x0) * (x[i] - x0);
    vm += v[i];
  }
  ms /= static_cast<double>(x.size());
  vm /= static_cast<double>(x.size());
  return std::max(ms - vm, (q - dof) / (sw - sw2 / sw));
}

// Adds to each component's variance the squared change of its frequency and damping in
// another fit of it (`other`, component by component; one that moved by more than 10 % is a
// different line and adds nothing).
void add_differences(std::vector<Drift>& drift, const std::vector<Component>& fit,
                     const std::vector<Component>& other) {
  for (std::size_t k = 0; k < fit.size() && k < other.size() && k < drift.size(); ++k) {
    const PoleEstimate a = pole_estimate(fit[k], Eigen::Matrix4d::Zero());
    const PoleEstimate b = pole_estimate(other[k], Eigen::Matrix4d::Zero());
    if (std::abs(b.frequency_hz - a.frequency_hz) > 0.1 * a.frequency_hz) continue;
    drift[k].frequency_var += std::pow(b.frequency_hz - a.frequency_hz, 2);
    drift[k].damping_var += std::pow(b.damping - a.damping, 2);
  }
}

// How much the modes vary over the window. The window is cut into equal parts (at most four)
// that each hold at least four cycles of the slowest decaying component and resolve the closest
// pair (2/Δf); the model is refitted on each part, and for every component significant there
// (energy above the significance threshold times the noise floor's variance)
// the scatter of its frequency and damping over the parts is set against their noise standard
// deviations. A mode whose frequency and damping drift with its amplitude (every real
// structure's do) scatters more than the noise allows: the excess is the spread of the mode
// over the window, which the reported standard deviation must include for independent parts of
// one record to agree, and for a shaper built from f ± 2σ to cover the decay it was measured on.
std::vector<Drift> drift_of(const Samples& s, const ModelFit& fit, double threshold,
                            double floor_var, double noise_correction) {
  std::vector<Drift> out(fit.components.size());
  if (!s.uniform || fit.components.empty()) return out;
  const double duration = s.tau.back() - s.tau.front();
  // One component per resonance (the most energetic; the others of a cluster are reported as
  // part of it): refitting a cluster of near-coincident components on a part would be
  // ill-conditioned, and its spacing would ask for parts longer than the window.
  std::vector<std::size_t> order(fit.components.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::vector<double> energy(order.size());
  for (std::size_t k = 0; k < order.size(); ++k)
    energy[k] = detail::component_energy(s, fit.components[k]);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return energy[a] > energy[b]; });
  std::vector<bool> main(fit.components.size(), false);
  for (std::size_t k : order) {
    const Component& c = fit.components[k];
    if (!(c.sigma > 0.0)) continue;
    bool part = false;
    for (std::size_t j = 0; j < main.size(); ++j) {
      const Component& m = fit.components[j];
      part = part || (main[j] &&
                      part_of(c.omega, c.sigma, energy[k], m.omega, m.sigma, energy[j], duration));
    }
    main[k] = !part;
  }
  std::vector<double> freqs;
  for (std::size_t k = 0; k < main.size(); ++k)
    if (main[k]) freqs.push_back(fit.components[k].omega / (2.0 * kPi));
  if (freqs.empty()) return out;
  std::sort(freqs.begin(), freqs.end());
  double gap = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < freqs.size(); ++i) gap = std::min(gap, freqs[i] - freqs[i - 1]);
  const double part_s = std::max(4.0 / freqs.front(), std::isfinite(gap) ? 2.0 / gap : 0.0);
  std::size_t parts = std::min<std::size_t>(4, static_cast<std::size_t>(duration / part_s));
  const std::size_t params = 1 + 4 * freqs.size();
  while (parts >= 2 && s.size() / parts < 12 * params) --parts;
  if (parts < 2) return out;
  std::vector<std::vector<double>> fx(fit.components.size()), fv(fit.components.size()),
      zx(fit.components.size()), zv(fit.components.size());
  for (std::size_t p = 0; p < parts; ++p) {
    const std::size_t i0 = p * s.size() / parts, i1 = (p + 1) * s.size() / parts;
    Samples seg;
    seg.rate_hz = s.rate_hz;
    const double tau0 = s.tau[i0];
    for (std::size_t i = i0; i < i1; ++i) {
      seg.tau.push_back(s.tau[i] - tau0);
      seg.y.push_back(s.y[i]);
    }
    const std::vector<Component> here = shifted(fit.components, -tau0);
    std::vector<Component> kept;
    std::vector<std::size_t> index;
    for (std::size_t k = 0; k < here.size(); ++k) {
      if (main[k] && detail::component_energy(seg, here[k]) >= threshold * floor_var) {
        kept.push_back(here[k]);
        index.push_back(k);
      }
    }
    if (kept.empty()) continue;
    const ModelFit f = detail::nonlinear_fit(seg, kept, fit.offset, 30);
    const Eigen::MatrixXd cov =
        detail::model_covariance(seg, f.offset, f.components, std::max(f.noise_var, 1e-300));
    if (cov.size() == 0) continue;
    for (std::size_t j = 0; j < kept.size(); ++j) {
      const Component& c = f.components[j];
      const Component& g = fit.components[index[j]];
      // A part whose fit wandered off to another line says nothing about this one.
      if (!(c.sigma > -0.5 * g.sigma - 1.0) || std::abs(c.omega - g.omega) > 0.1 * g.omega)
        continue;
      const PoleEstimate e =
          pole_estimate(c, cov.block<4, 4>(1 + 4 * static_cast<Eigen::Index>(j),
                                           1 + 4 * static_cast<Eigen::Index>(j)) *
                               noise_correction);
      if (!(e.frequency_std_hz > 0.0) || !std::isfinite(e.frequency_std_hz) ||
          !(e.damping_std > 0.0) || !std::isfinite(e.damping_std))
        continue;
      fx[index[j]].push_back(e.frequency_hz);
      fv[index[j]].push_back(e.frequency_std_hz * e.frequency_std_hz);
      zx[index[j]].push_back(e.damping);
      zv[index[j]].push_back(e.damping_std * e.damping_std);
    }
  }
  for (std::size_t k = 0; k < out.size(); ++k) {
    const PoleEstimate reported = pole_estimate(fit.components[k], Eigen::Matrix4d::Zero());
    out[k].frequency_var = excess_variance(fx[k], fv[k], reported.frequency_hz);
    out[k].damping_var = excess_variance(zx[k], zv[k], reported.damping);
  }
  return out;
}

// ---- the peak methods, one mode at a time ---------------------------------------------------

// The importance of a mode to a shaper: its displacement amplitude, the acceleration amplitude
// over ω_n². What a robot's end-effector overshoots by is the displacement; a high mode carries
// a large acceleration for a tiny motion.
double displacement_of(double amplitude, double frequency_hz) {
  const double wn = 2.0 * kPi * frequency_hz;
  return amplitude / (wn * wn);
}

// The peak methods read one oscillation at a time. Each spectral peak of the window (the most
// important by displacement first) is isolated by a linear-phase band-pass whose cut-offs lie
// halfway to the neighbouring peaks (50 dB stopbands, transitions 60 % of the nearer gap): an
// FIR maps e^{λt} to H(λ) e^{λt} exactly once its support lies inside the decay, so the
// isolated oscillation keeps the mode's frequency and damping, and its amplitude is H(λ)
// times the mode's. A mode whose neighbour is too close for such a filter to fit in half the
// window cannot be read by its peaks; the reason goes to `note`. The components come back in
// the frame of `grid`, with a block-diagonal covariance (offset first).
ModelFit peak_method_modes(const Samples& grid, IdentifyMethod method, std::size_t wanted,
                           double fmin_hz, double fmax_hz, double threshold, double noise_floor_var,
                           std::string& note, std::vector<double>& tried_hz) {
  ModelFit out;
  const double duration = grid.tau.back() - grid.tau.front();
  const auto peaks =
      detail::spectral_peaks(grid.y, grid.rate_hz, 1.5 / duration, 0.45 * grid.rate_hz);
  std::vector<detail::SpectralPeak> candidates;
  for (const auto& p : peaks)
    if (p.frequency_hz >= fmin_hz && p.frequency_hz <= fmax_hz && p.relative_amplitude >= 0.03)
      candidates.push_back(p);
  std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
    return displacement_of(a.relative_amplitude, a.frequency_hz) >
           displacement_of(b.relative_amplitude, b.frequency_hz);
  });
  const std::size_t count = std::min<std::size_t>(candidates.size(), wanted > 0 ? wanted : 8);
  const double noise = detail::periodogram_noise_std(grid.y);
  std::vector<Eigen::Matrix4d> blocks;
  for (std::size_t i = 0; i < count; ++i) {
    const double f = candidates[i].frequency_hz;
    const double own = std::max(candidates[i].width_hz, 1.0 / duration);
    double found_below = 0.0, found_above = 0.0;
    for (const auto& p : peaks) {
      if (p.relative_amplitude < 0.01 || std::abs(p.frequency_hz - f) <= own) continue;
      if (p.frequency_hz < f) found_below = std::max(found_below, p.frequency_hz);
      if (p.frequency_hz > f && (found_above == 0.0 || p.frequency_hz < found_above))
        found_above = p.frequency_hz;
    }
    // Where the window is long enough, the band also stops short of the harmonics (2f: a real
    // structure's decay is not a pure sinusoid, and a harmonic 30 dB down, invisible next to
    // a stronger mode, still flattens the peaks) and of f/2.
    double below = 0.0, above = 0.0, gap = 0.0, attenuation = 50.0;
    Decimator bp;
    for (const bool harmonics : {true, false}) {
      below = harmonics ? std::max(found_below, 0.5 * f) : found_below;
      above =
          harmonics ? (found_above > 0.0 ? std::min(found_above, 2.0 * f) : 2.0 * f) : found_above;
      gap = std::numeric_limits<double>::infinity();
      if (below > 0.0) gap = std::min(gap, f - below);
      if (above > 0.0) gap = std::min(gap, above - f);
      bp = std::isfinite(gap) ? detail::design_bandpass(
                                    grid.rate_hz, below > 0.0 ? 0.5 * (below + f) : 0.0,
                                    above > 0.0 ? 0.5 * (f + above) : 0.0, 0.6 * gap, attenuation)
                              : detail::design_bandpass(grid.rate_hz, 0.0, 0.0, 1.0);
      if (!harmonics || 4 * bp.taps.size() <= grid.size()) break;
      // Without the harmonics, a 40 dB stopband: a neighbour within 10 dB of the mode leaks
      // at −50 dB, far below what moves a peak, and the filter is a quarter shorter.
      bp = detail::design_bandpass(grid.rate_hz, 0.0, 0.0, 1.0);
      attenuation = 40.0;
    }
    if (2 * bp.taps.size() > grid.size()) {
      const double neighbour =
          (above == 0.0 || (below > 0.0 && f - below < above - f)) ? below : above;
      note += std::string(note.empty() ? "" : "; ") + "the peaks of the mode near " + fmt(f) +
              " Hz cannot be read apart from its neighbour at " + fmt(neighbour) +
              " Hz in a window of " + fmt(duration) + " s (separating them needs " +
              fmt(2.0 * static_cast<double>(bp.taps.size()) / grid.rate_hz) +
              " s); the model-based methods (auto, nls) resolve it";
      continue;
    }
    // The isolated oscillation is band-limited below the upper cut-off: kept at about 16
    // samples per cycle (a peak's parabola through three samples of a heavily oversampled
    // cycle would follow the noise, not the peak).
    std::size_t stride = 1;
    if (above > 0.0) {
      const double top = 0.5 * (f + above) + 0.3 * gap;
      stride = static_cast<std::size_t>(std::max(
          1.0, std::floor(std::min(grid.rate_hz / (16.0 * f), grid.rate_hz / (2.0 * top)))));
    }
    Samples iso;
    iso.rate_hz = grid.rate_hz / static_cast<double>(stride);
    double tap_energy = 0.0;
    for (double h : bp.taps) tap_energy += h * h;
    for (std::size_t j = 0; j + bp.taps.size() <= grid.size(); j += stride) {
      double v = 0.0;
      for (std::size_t m = 0; m < bp.taps.size(); ++m) v += bp.taps[m] * grid.y[j + m];
      iso.y.push_back(v);
      iso.tau.push_back(grid.tau[j + bp.delay()]);
    }
    const double iso_noise = noise * std::sqrt(tap_energy);
    ModelFit f1 = method == IdentifyMethod::log_decrement ? detail::log_decrement(iso, iso_noise)
                                                          : detail::two_peak(iso, iso_noise);
    if (f1.components.empty()) {
      note += std::string(note.empty() ? "" : "; ") + "the oscillation near " + fmt(f) +
              " Hz has too few clean peaks above the noise for the " +
              std::string(to_string(method)) + " method";
      continue;
    }
    Component c = f1.components.front();
    if (std::abs(c.omega / (2.0 * kPi) - f) > std::max(0.1 * f, 3.0 * own)) {
      note += std::string(note.empty() ? "" : "; ") + "the peaks near " + fmt(f) +
              " Hz do not follow one oscillation (they read " + fmt(c.omega / (2.0 * kPi)) + " Hz)";
      continue;
    }
    const std::complex<double> g = bp.gain({-c.sigma, c.omega});
    const std::complex<double> amp = std::complex<double>(c.a, -c.b) / g;
    c.a = amp.real();
    c.b = -amp.imag();
    if (!(detail::component_energy(grid, c) >=
          threshold * std::max(noise * noise, noise_floor_var))) {
      tried_hz.push_back(f);  // read, but not significant
      continue;
    }
    tried_hz.push_back(-f);  // read: checked against what is reported
    Eigen::Matrix4d b = f1.covariance.size() ? Eigen::Matrix4d(f1.covariance.block<4, 4>(1, 1))
                                             : Eigen::Matrix4d::Zero();
    b.block<2, 2>(2, 2) /= std::norm(g);
    b.block<2, 2>(0, 2) /= std::abs(g);
    b.block<2, 2>(2, 0) /= std::abs(g);
    out.components.push_back(c);
    blocks.push_back(b);
  }
  if (out.components.empty()) return out;
  // The offset: what the chosen oscillations leave on average.
  const std::vector<double> r = detail::residuals(grid, 0.0, out.components);
  double mean = 0.0, rss = 0.0;
  for (double v : r) mean += v;
  mean /= static_cast<double>(r.size());
  for (double v : r) rss += (v - mean) * (v - mean);
  out.offset = mean;
  out.rss = rss;
  out.noise_var = std::max(rss / std::max(1.0, static_cast<double>(r.size()) - 1.0 -
                                                   4.0 * static_cast<double>(blocks.size())),
                           noise_floor_var);
  const auto k = static_cast<Eigen::Index>(blocks.size());
  out.covariance = Eigen::MatrixXd::Zero(1 + 4 * k, 1 + 4 * k);
  out.covariance(0, 0) = out.noise_var / static_cast<double>(r.size());
  for (Eigen::Index i = 0; i < k; ++i)
    out.covariance.block<4, 4>(1 + 4 * i, 1 + 4 * i) = blocks[static_cast<std::size_t>(i)];
  out.order = 2 * blocks.size();
  return out;
}

// A mode's energy in a window much longer than its decay, ∝ A² / σ: which of two components of
// one resonance is its main part.
double line_energy(const IdentifiedMode& m) {
  const double sigma = std::max(m.damping_ratio, 1e-6) * 2.0 * kPi * m.frequency_hz;
  return m.amplitude * m.amplitude / sigma;
}

IdentifyResult identify_impl(const TimeAxis& t, std::span<const double> x,
                             const IdentifyOptions& options) {
  const std::size_t n = x.size();
  if (n < 16)
    throw InvalidData("the record has " + std::to_string(n) + " samples; at least 16 are needed");
  IdentifyResult result;
  result.method = options.method;
  const auto finish = [&](IdentifyStatus status, std::string message) {
    result.status = status;
    result.message = std::move(message);
    return result;
  };

  // 1. The part of the record the options allow; nothing to do if it does not vary.
  const std::size_t b0 = options.start_s ? t.index_at(*options.start_s) : 0;
  std::size_t e0 = options.end_s ? std::min(n, t.index_at(*options.end_s) + 1) : n;
  if (e0 <= b0 + 1) {
    throw InvalidArgument("the window " + fmt(options.start_s.value_or(t.front())) + " .. " +
                          fmt(options.end_s.value_or(t.back())) +
                          " s holds no samples of the record (" + fmt(t.front()) + " .. " +
                          fmt(t.back()) + " s)");
  }
  const std::span<const double> xw = x.subspan(b0, e0 - b0);
  result.sample_rate_hz = 1.0 / median_interval(t, b0, e0);
  result.quantum = options.quantum > 0.0 ? options.quantum : detect_quantum(xw);
  result.segment = {t[b0], t[e0 - 1], b0, e0};
  const auto [lo_it, hi_it] = std::minmax_element(xw.begin(), xw.end());
  if (*hi_it - *lo_it <= result.quantum * 1.000001) {
    result.offset = 0.5 * (*lo_it + *hi_it);
    return finish(IdentifyStatus::no_signal, "the signal is constant (" + fmt(result.offset) +
                                                 ") over " + fmt(t[b0]) + " .. " + fmt(t[e0 - 1]) +
                                                 " s: nothing vibrates");
  }

  // 2. Clipped samples: the window starts after the last one.
  const std::vector<std::size_t> clipped =
      clipped_samples(xw, options.sensor_range, result.quantum);
  result.clipped_samples = clipped.size();
  const std::size_t first = clipped.empty() ? b0 : b0 + clipped.back() + 1;
  const auto too_short = [&](std::size_t from, std::size_t to) {
    result.segment = {t[std::min(from, n - 1)], t[to - 1], from, to};
    return finish(IdentifyStatus::too_few_cycles,
                  "the decay window " + fmt(t[std::min(from, n - 1)]) + " .. " + fmt(t[to - 1]) +
                      " s is too short to identify a mode in");
  };
  if (e0 < first + 16) return too_short(first, e0);

  // 3. Uniform samples from there: the input itself, or a cubic resampling of non-uniform
  //    stamps (jitter above 0.1 % of the median interval; below that it is the rounding of
  //    printed time stamps).
  const double dt_med = median_interval(t, first, e0);
  double jitter = 0.0;
  if (t.stamped()) {
    for (std::size_t i = first + 1; i < e0; ++i)
      jitter = std::max(jitter, std::abs(t[i] - t[i - 1] - dt_med));
  }
  const bool uniform = jitter <= 1e-3 * dt_med;
  std::vector<double> resampled;
  std::span<const double> u0;  // still carrying the offset (removed after filtering)
  double rate = 0.0;
  if (uniform) {
    u0 = x.subspan(first, e0 - first);
    rate = static_cast<double>(e0 - first - 1) / (t[e0 - 1] - t[first]);
  } else {
    rate = 1.0 / dt_med;
    const auto count = static_cast<std::size_t>(std::floor((t[e0 - 1] - t[first]) * rate)) + 1;
    resampled = resample(t.stamps().subspan(first, e0 - first), x.subspan(first, e0 - first),
                         t[first], dt_med, count);
    u0 = resampled;
    result.resampled = true;
  }
  result.sample_rate_hz = rate;
  const double fmin = options.band_hz ? options.band_hz->low : 0.0;
  const double fmax_search =
      options.band_hz ? std::min(options.band_hz->high, 0.45 * rate) : 0.45 * rate;

  // 4. The free decay between motions, unless the start is given: the stretch where the
  //    record's slowly varying part (the arm's rigid-body acceleration) rests, after the motion
  //    before it and up to the next (find_decay_region). The start is then searched inside it
  //    (5.) and moved back as far as the fitted model explains the record (7.).
  std::vector<detail::SpectralPeak> peaks = detail::spectral_peaks(
      u0, rate, 1.5 / (static_cast<double>(u0.size() - 1) / rate), 0.45 * rate);
  std::size_t base = 0, earliest = 0;
  if (!options.start_s) {
    const DecayRegion region = find_decay_region(u0, rate, peaks, fmin, fmax_search,
                                                 static_cast<double>(u0.size() - 1) / rate);
    if (region.end - region.begin >= 16 && (region.begin > 0 || region.end < u0.size())) {
      if (region.end < u0.size()) {
        e0 = uniform
                 ? first + region.end
                 : std::min(e0, t.index_at(t[first] + static_cast<double>(region.end) / rate) + 1);
        u0 = u0.first(region.end);
      }
      base = region.begin;
      earliest = region.earliest;
      peaks = detail::spectral_peaks(u0.subspan(base), rate,
                                     1.5 / (static_cast<double>(u0.size() - base - 1) / rate),
                                     0.45 * rate);
    }
  }
  const std::span<const double> ud = u0.subspan(base);
  const double offset0 = sampled_median(ud);

  // 5. Band: the given one, or up to the highest spectral peak that clears the noise and lies
  //    within −30 dB of the strongest (the N most important by displacement with `modes` = N);
  //    a short-lived mode's peak is lower than its amplitude suggests by its decay time, hence
  //    the wide margin. The record is band-limited to 1.25 times that and decimated to
  //    samples_per_cycle samples per cycle of it, by a linear-phase FIR whose edges are
  //    discarded: an FIR maps e^{λt} to H(λ) e^{λt} exactly once its support lies inside the
  //    decay, so frequency and damping pass untouched and the amplitude is corrected by H(λ)
  //    (a forward–backward IIR would leave start-up transients that decay only slowly).
  const double record_s = static_cast<double>(ud.size() - 1) / rate;
  double f_high = 0.0;
  if (options.band_hz) {
    f_high = std::min(options.band_hz->high, 0.45 * rate);
  } else {
    std::vector<detail::SpectralPeak> ranked = peaks;
    if (options.modes > 0) {
      std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
        return displacement_of(a.relative_amplitude, a.frequency_hz) >
               displacement_of(b.relative_amplitude, b.frequency_hz);
      });
    }
    for (std::size_t i = 0; i < ranked.size(); ++i) {
      const bool wanted = options.modes > 0
                              ? i < options.modes && ranked[i].relative_amplitude >= 0.001
                              : ranked[i].relative_amplitude >= 0.03;
      if (wanted) f_high = std::max(f_high, ranked[i].frequency_hz);
    }
    if (f_high <= 0.0) f_high = 0.45 * rate;
  }
  const double passband = std::min(1.25 * f_high, 0.45 * rate);
  const double f_report_hi = options.band_hz ? options.band_hz->high : passband;
  double f_dominant = 0.0;  // the strongest spectral peak in the band, for the envelope
  for (const auto& p : peaks) {
    if (p.frequency_hz >= fmin && p.frequency_hz <= f_report_hi) {
      f_dominant = p.frequency_hz;
      break;
    }
  }
  auto factor = static_cast<std::size_t>(std::floor(rate / (options.samples_per_cycle * f_high)));
  auto design = [&] {
    if (factor < 2) factor = 1;
    return detail::design_decimator(rate, factor, passband);
  };
  Decimator dec = design();
  while (factor >= 2 && dec.taps.size() + 12 * factor > ud.size()) {
    factor /= 2;
    dec = design();
  }

  // 6. Start of the decay inside the quiet stretch, unless given: where the envelope of the
  //    band-limited signal first reaches 80 % of its largest value (an impact from rest, a
  //    stretch that begins while the motion's last vibration swings out). The envelope is
  //    √(y² + (y'/ω)²) at the dominant frequency, so the start does not wait up to a quarter
  //    cycle for the signal to swing out; a decay that starts with the stretch starts at its
  //    first sample.
  std::size_t skip = base;
  if (!options.start_s) {
    const std::vector<double> smooth =
        dec.taps.size() > 1 ? detail::decimate(ud, dec) : std::vector<double>(ud.begin(), ud.end());
    const double step_rate = rate / static_cast<double>(factor);
    const double w = 2.0 * kPi * (f_dominant > 0.0 ? f_dominant : f_high);
    std::vector<double> envelope(smooth.size());
    for (std::size_t j = 0; j < smooth.size(); ++j) {
      double slope = 0.0;  // second-order differences, one-sided at the ends
      if (smooth.size() >= 3) {
        if (j == 0) {
          slope = (-3.0 * smooth[0] + 4.0 * smooth[1] - smooth[2]) * 0.5 * step_rate;
        } else if (j + 1 == smooth.size()) {
          slope = (3.0 * smooth[j] - 4.0 * smooth[j - 1] + smooth[j - 2]) * 0.5 * step_rate;
        } else {
          slope = (smooth[j + 1] - smooth[j - 1]) * 0.5 * step_rate;
        }
      }
      // Unfiltered samples are not oversampled enough for a derivative through the noise.
      envelope[j] = dec.taps.size() > 1 ? std::hypot(smooth[j] - offset0, slope / w)
                                        : std::abs(smooth[j] - offset0);
    }
    if (!envelope.empty()) {
      const double peak = *std::max_element(envelope.begin(), envelope.end());
      std::size_t j = 0;
      while (j + 1 < envelope.size() && envelope[j] < 0.8 * peak) ++j;
      skip = base + (j == 0 ? 0 : j * factor + dec.delay());
    }
  }
  // A start that leaves too little to fit (the envelope of pure noise peaks anywhere) falls
  // back to the beginning of the stretch: the fit then finds whatever there is, or nothing.
  if (u0.size() < skip + std::max<std::size_t>(64, dec.taps.size() + 12 * factor)) skip = base;
  if (u0.size() < skip + 16) {
    const std::size_t at =
        uniform ? first + skip
                : std::min(t.index_at(t[first] + static_cast<double>(skip) / rate), e0 - 1);
    return too_short(at, e0);
  }
  while (factor >= 2 && dec.taps.size() + 12 * factor > u0.size() - skip) {
    factor /= 2;
    dec = design();
  }
  result.decimation = factor;
  double tap_energy = 0.0;
  for (double h : dec.taps) tap_energy += h * h;

  // 7. The samples the estimators see (τ relative to t0): decimated, offset removed. The
  //    nonlinear fit uses the actual stamps when nothing is filtered.
  Samples grid, fitted;
  double t0 = 0.0;
  std::size_t start = 0, end = e0;
  double noise_floor_var = 0.0;
  const auto build = [&] {
    const std::span<const double> u = u0.subspan(skip);
    t0 = t[first] + static_cast<double>(skip) / rate;
    start = uniform ? first + skip : std::min(t.index_at(t0 - 1e-9 / rate), e0 - 1);
    end = e0;
    grid = {};
    grid.rate_hz = rate / static_cast<double>(factor);
    grid.y =
        dec.taps.size() > 1 ? detail::decimate(u, dec) : std::vector<double>(u.begin(), u.end());
    for (double& v : grid.y) v -= offset0;
    for (std::size_t j = 0; j < grid.y.size(); ++j)
      grid.tau.push_back((static_cast<double>(j * factor) + static_cast<double>(dec.delay())) /
                         rate);
    fitted = grid;
    if (!uniform && dec.taps.size() == 1) {
      fitted.uniform = false;
      fitted.tau.clear();
      fitted.y.clear();
      for (std::size_t i = start; i < e0; ++i) {
        fitted.tau.push_back(t[i] - t0);
        fitted.y.push_back(x[i] - offset0);
      }
    }
    double mean_square = 0.0;
    for (double v : fitted.y) mean_square += v * v;
    mean_square /= static_cast<double>(std::max<std::size_t>(1, fitted.size()));
    // Below this the residual cannot be: quantisation noise, and a 120 dB dynamic range.
    noise_floor_var =
        std::max(result.quantum * result.quantum / 12.0 * tap_energy, 1e-12 * mean_square);
  };
  build();
  result.fit_sample_rate_hz = grid.rate_hz;

  // 8. Estimate; move the start back as far as the model explains the record; end the window
  //    where the envelope meets the noise floor; refit.
  const bool model_based = options.method == IdentifyMethod::automatic ||
                           options.method == IdentifyMethod::nls ||
                           options.method == IdentifyMethod::matrix_pencil;
  const bool peak_method = !model_based;
  ModelFit fit;
  std::vector<Component> seeds;
  std::size_t order = 0;
  double floor_std = 0.0;
  std::string peak_note;
  std::vector<double> peak_candidates;  // the peak methods' readings (< 0: significant)
  bool extended = false, trimmed = false, transient = false;
  const auto threshold_of = [](std::size_t samples) {
    // Significance: a component must carry this many times the noise variance in energy.
    // A component fitted to white noise collects about 2 ln N (the largest of N periodogram
    // ordinates, with damping as a further free parameter), so 2 ln N + 20 keeps false
    // modes out (none in the white-noise tests) while a mode at 0 dB SNR passes easily.
    return 2.0 * std::log(static_cast<double>(samples)) + 20.0;
  };
  for (int pass = 0; pass < 5; ++pass) {
    if (fitted.size() < 12) return too_short(start, end);
    const double threshold = threshold_of(fitted.size());
    switch (options.method) {
      case IdentifyMethod::automatic:
      case IdentifyMethod::matrix_pencil:
        if (pass == 0 || options.method == IdentifyMethod::matrix_pencil) {
          // Seeding the nonlinear fit needs no more than a pencil of 64 (the eigenproblem
          // grows as L³); the Matrix Pencil on its own keeps Hua and Sarkar's N/3.
          seeds = detail::matrix_pencil(grid.y, grid.rate_hz, 2 * options.modes, order,
                                        options.method == IdentifyMethod::automatic ? 64 : 160);
          if (seeds.empty() && options.method == IdentifyMethod::automatic) {
            seeds = detail::periodogram_seeds(grid.y, grid.rate_hz,
                                              std::max<std::size_t>(options.modes, 8), 0.0,
                                              0.5 * grid.rate_hz);
          }
          seed_amplitudes(fitted, seeds, fit.offset, fmin, f_report_hi);
        } else {
          seeds = fit.components;
        }
        fit = fit_and_prune(fitted, seeds, fit.offset, options.method == IdentifyMethod::automatic,
                            threshold, noise_floor_var);
        break;
      case IdentifyMethod::nls:
        if (pass == 0) {
          seeds = detail::periodogram_seeds(grid.y, grid.rate_hz,
                                            std::max<std::size_t>(options.modes, 8), 1.5 / record_s,
                                            0.5 * grid.rate_hz);
          order = 2 * seeds.size();
          seed_amplitudes(fitted, seeds, fit.offset, fmin, f_report_hi);
        } else {
          seeds = fit.components;
        }
        fit = fit_and_prune(fitted, seeds, fit.offset, true, threshold, noise_floor_var);
        break;
      case IdentifyMethod::log_decrement:
      case IdentifyMethod::two_peak:
        fit = peak_method_modes(grid, options.method, options.modes, fmin, f_report_hi, threshold,
                                noise_floor_var, peak_note, peak_candidates);
        order = fit.order;
        break;
    }
    // What the first fit left: a line the seeds missed (a weaker mode next to a stronger one,
    // masked in the spectrum of the record) stands out in the residual's. Seeded there and
    // refitted with the rest, it is kept if significant.
    if (pass == 0 && options.method != IdentifyMethod::matrix_pencil && !peak_method &&
        !fit.components.empty()) {
      const std::vector<double> r = detail::residuals(grid, fit.offset, fit.components);
      std::vector<Component> more =
          detail::periodogram_seeds(r, grid.rate_hz, 4, 1.5 / record_s, 0.5 * grid.rate_hz);
      const double duration = grid.tau.back() - grid.tau.front();
      // Not next to a fitted line: what a mode drifting with its amplitude leaves there is
      // the drift (a narrow-band residue), which a second component would split the mode by.
      std::erase_if(more, [&](const Component& c) {
        return std::any_of(fit.components.begin(), fit.components.end(), [&](const Component& k) {
          return std::abs(k.omega - c.omega) < std::max(0.05 * k.omega, kPi / duration);
        });
      });
      if (!more.empty()) {
        std::vector<Component> all = fit.components;
        double offset = fit.offset, rss = 0.0;
        all.insert(all.end(), more.begin(), more.end());
        if (detail::solve_amplitudes(fitted, all, offset, rss)) {
          ModelFit refit =
              fit_and_prune(fitted, all, offset, options.method != IdentifyMethod::matrix_pencil,
                            threshold, noise_floor_var);
          // Kept only if it adds lines apart from the others: a refit that splits a fitted
          // mode into two within 5 % of each other has fitted its drift, not a new mode.
          bool split = false;
          for (std::size_t i = 0; i < refit.components.size(); ++i)
            for (std::size_t j = 0; j < i; ++j)
              split = split ||
                      std::abs(refit.components[i].omega - refit.components[j].omega) <
                          0.05 * std::max(refit.components[i].omega, refit.components[j].omega);
          if (!split && refit.components.size() > fit.components.size() && refit.rss < fit.rss)
            fit = refit;
        }
      }
    }
    // The noise floor: the median of the residual's periodogram. Unlike the residual
    // variance it ignores what the model misses near the modes (a mode drifting with its
    // amplitude leaves narrow-band residue there), so it measures the noise alone.
    floor_std =
        std::max(detail::periodogram_noise_std(detail::residuals(grid, fit.offset, fit.components)),
                 std::sqrt(noise_floor_var));
    if (fit.components.empty()) break;
    if (peak_method) {
      // The peaks follow what is left of a motion at the start as readily as the mode: the
      // same trim of the start as for the model-based methods (trim_front).
      if (!options.start_s && !trimmed && fitted.uniform) {
        trimmed = true;
        const std::size_t ahead = trim_front(fitted, fit, factor, dec.noise_correction());
        if (ahead > 0 && skip + ahead + 64 < u0.size()) {
          skip += ahead;
          build();
          continue;
        }
      }
      break;
    }
    // The start found from the envelope may lie inside what is left of the motion (a servo
    // settling onto its target): move it past the periods the model does not explain. Or it
    // may lie after the decay's true start (a beat, the conservative end of a motion): extend
    // it back while the model explains the samples.
    if (!options.start_s && !trimmed && fitted.uniform) {
      trimmed = true;
      const std::size_t ahead = trim_front(fitted, fit, factor, dec.noise_correction());
      if (ahead > 0 && skip + ahead + 64 < u0.size()) {
        skip += ahead;
        earliest = skip;
        transient = true;
        fit.components = shifted(fit.components, -static_cast<double>(ahead) / rate);
        build();
        continue;
      }
    }
    if (!options.start_s && !extended && fitted.uniform) {
      extended = true;
      const std::size_t back =
          extend_back(u0, skip, earliest, dec, offset0, fit, rate, dec.noise_correction());
      if (back > 0) {
        skip -= back;
        fit.components = shifted(fit.components, static_cast<double>(back) / rate);
        build();
        continue;
      }
    }
    // The window ends where the last decaying component meets the floor in its own band.
    // (Against the per-sample floor it would end far too early at low SNR: what lies beyond
    // a cut at x = σ t_cut is a fixed fraction e^{−2x}(1 + 2x + 2x²) of the information about
    // the damping, whatever the noise.)
    const double window_s = fitted.tau.back() - fitted.tau.front();
    double tau_cut = -1.0;
    bool decaying = false;
    for (const Component& c : fit.components) {
      if (c.sigma <= 0.0) continue;
      decaying = true;
      const double floor =
          options.noise_floor_ratio * component_floor(c, floor_std, window_s, grid.rate_hz);
      tau_cut = std::max(tau_cut, std::log(std::max(c.amplitude() / floor, 1.0)) / c.sigma);
    }
    if (!decaying) break;
    std::size_t cut = 0;
    while (cut < fitted.size() && fitted.tau[cut] <= tau_cut) ++cut;
    const std::size_t min_keep = std::max<std::size_t>(24, 12 * fit.components.size());
    if (cut >= fitted.size() || cut < min_keep || cut > fitted.size() * 9 / 10) break;
    const double tau_end = fitted.tau[cut - 1];
    fitted.y.resize(cut);
    fitted.tau.resize(cut);
    std::size_t keep_grid = 0;
    while (keep_grid < grid.size() && grid.tau[keep_grid] <= tau_end + 1e-12) ++keep_grid;
    grid.y.resize(keep_grid);
    grid.tau.resize(keep_grid);
    end = std::min(end, t.index_at(t0 + tau_end + static_cast<double>(dec.delay()) / rate) + 1);
  }
  result.model_order = order;
  result.iterations =
      options.method == IdentifyMethod::automatic || options.method == IdentifyMethod::nls
          ? fit.iterations
          : 0;
  result.converged = fit.converged;
  result.fit_samples = fitted.size();
  result.segment = {t0, t[end - 1], start, end};
  result.offset = offset0 + fit.offset;
  if (fit.covariance.size() == 0 && !fit.components.empty())
    fit.covariance = detail::model_covariance(fitted, fit.offset, fit.components, fit.noise_var);
  result.noise_std = std::sqrt(fit.noise_var / tap_energy);
  result.misfit = floor_std > 0.0 ? std::sqrt(fit.noise_var) / floor_std : 1.0;
  double tss = 0.0, mean = 0.0;
  for (double v : fitted.y) mean += v;
  mean /= static_cast<double>(fitted.size());
  for (double v : fitted.y) tss += (v - mean) * (v - mean);
  result.r_squared = tss > 0.0 ? std::clamp(1.0 - fit.rss / tss, 0.0, 1.0) : 0.0;

  // 9. Classify: in the band, at least two cycles above the noise, decaying significantly
  //    (against the noise alone: drift says nothing about whether a line decays). Then the
  //    spread of each mode over the window joins its standard deviations (drift_of).
  Outcome outcome;
  const double fit_duration = fitted.tau.back() - fitted.tau.front() + 1.0 / grid.rate_hz;
  const double noise_correction = dec.noise_correction();
  std::vector<Drift> drift =
      drift_of(fitted, fit, threshold_of(fitted.size()), floor_std * floor_std, noise_correction);
  // The Matrix Pencil is a subspace estimate: on a record that is not exactly its model (a
  // drifting mode) it can sit away from the least-squares fit by more than the noise allows.
  // Its distance from that fit, seeded by it, is part of its uncertainty.
  if (options.method == IdentifyMethod::matrix_pencil && !fit.components.empty()) {
    add_differences(drift, fit.components,
                    detail::nonlinear_fit(fitted, fit.components, fit.offset, 30).components);
  }
  // Where a transient had to be cut from the window's start (a settling motion), what is left
  // of it is within the noise but still pulls the fit: the change of the modes when the window
  // starts one period later is part of their uncertainty.
  if (transient && model_based && fitted.uniform && !fit.components.empty()) {
    const Consistency test(fit, fitted.rate_hz, noise_correction);
    if (fitted.size() > 4 * test.period) {
      Samples later;
      later.rate_hz = fitted.rate_hz;
      const double tau0 = fitted.tau[test.period];
      for (std::size_t i = test.period; i < fitted.size(); ++i) {
        later.tau.push_back(fitted.tau[i] - tau0);
        later.y.push_back(fitted.y[i]);
      }
      add_differences(
          drift, fit.components,
          detail::nonlinear_fit(later, shifted(fit.components, -tau0), fit.offset, 30).components);
    }
  }
  for (std::size_t k = 0; k < fit.components.size(); ++k) {
    const Component& c = fit.components[k];
    const std::complex<double> gain = dec.gain({-c.sigma, c.omega});
    const Eigen::Matrix4d cov = block_of(fit.covariance, k) * noise_correction;
    IdentifiedMode m = to_mode(c, cov, gain, result.noise_std);
    if (m.frequency_hz < fmin || m.frequency_hz > f_report_hi) continue;
    // Cycles it oscillates for: over the window, but only while its envelope is above the
    // noise floor and within 20 dB of its start. Two are needed for a mode; that is ζ below
    // about 0.18, well above robot modes, while a fit to an impact or a release (decaying
    // within a cycle or two) is no mode.
    double visible_s = fit_duration;
    if (c.sigma > 0.0) {
      const double floor = component_floor(c, floor_std, fit_duration, grid.rate_hz);
      visible_s = std::min({visible_s, std::log(std::max(c.amplitude() / floor, 1.0)) / c.sigma,
                            std::log(10.0) / c.sigma});
    }
    const double cycles = c.omega / (2.0 * kPi) * visible_s;
    if (cycles < 2.0) {
      // Under one cycle it is a transient, not an oscillation (noise fitted at the start of
      // the window, an impact): it says nothing about modes.
      if (cycles >= 1.0) outcome.too_few_cycles = true;
      continue;
    }
    // Decaying: significantly (ζ above 3 standard deviations: a persistent line passes by
    // chance in 0.1 % of records, against 2.3 % with 2) and measurably (at least 2 % of its
    // amplitude lost over the window).
    const bool decaying = m.damping_ratio > 3.0 * m.damping_std && c.sigma * fit_duration >= 0.02;
    m.frequency_std_hz =
        std::sqrt(m.frequency_std_hz * m.frequency_std_hz + drift[k].frequency_var);
    m.damping_std = std::sqrt(m.damping_std * m.damping_std + drift[k].damping_var);
    m.displacement_amplitude = displacement_of(m.amplitude, m.frequency_hz);
    (decaying ? outcome.modes : outcome.persistent).push_back(m);
  }
  // One mode per resonance in what is reported (part_of).
  {
    std::vector<IdentifiedMode> by_energy = outcome.modes;
    std::stable_sort(by_energy.begin(), by_energy.end(),
                     [](const IdentifiedMode& a, const IdentifiedMode& b) {
                       return line_energy(a) > line_energy(b);
                     });
    std::vector<IdentifiedMode> kept;
    for (const IdentifiedMode& m : by_energy) {
      const double wm = 2.0 * kPi * m.frequency_hz;
      const bool part = std::any_of(kept.begin(), kept.end(), [&](const IdentifiedMode& k) {
        const double wk = 2.0 * kPi * k.frequency_hz;
        return part_of(wm, m.damping_ratio * wm, line_energy(m), wk, k.damping_ratio * wk,
                       line_energy(k), fit_duration);
      });
      if (!part) kept.push_back(m);
    }
    outcome.modes = kept;
  }
  // The order a user shapes for: the N most important by displacement, then by frequency; the
  // one with the largest displacement is flagged dominant.
  const auto by_displacement = [](const IdentifiedMode& a, const IdentifiedMode& b) {
    return a.displacement_amplitude > b.displacement_amplitude;
  };
  const auto by_frequency = [](const IdentifiedMode& a, const IdentifiedMode& b) {
    return a.frequency_hz < b.frequency_hz;
  };
  std::stable_sort(outcome.modes.begin(), outcome.modes.end(), by_displacement);
  if (options.modes > 0 && outcome.modes.size() > options.modes)
    outcome.modes.resize(options.modes);
  if (!outcome.modes.empty()) outcome.modes.front().dominant = true;
  std::sort(outcome.modes.begin(), outcome.modes.end(), by_frequency);
  std::sort(outcome.persistent.begin(), outcome.persistent.end(), by_frequency);
  result.persistent = outcome.persistent;
  // A reading of the peak methods that gave no mode says why.
  for (const double c : peak_candidates) {
    const double f = std::abs(c);
    const bool reported = std::any_of(
        outcome.modes.begin(), outcome.modes.end(),
        [&](const IdentifiedMode& m) { return std::abs(m.frequency_hz - f) < 0.1 * f; });
    if (reported) continue;
    peak_note += std::string(peak_note.empty() ? "" : "; ") + "the oscillation near " + fmt(f) +
                 " Hz gives no mode by its peaks (" +
                 (c > 0.0 ? "they carry no significant energy"
                          : "no decay or too few cycles they can tell from the noise") +
                 "); auto or nls fit it from every sample";
  }
  const std::string where =
      " in " + fmt(result.segment.start_s) + " .. " + fmt(result.segment.end_s) + " s";
  if (outcome.modes.empty()) {
    if (outcome.too_few_cycles) {
      return finish(IdentifyStatus::too_few_cycles,
                    "the oscillation" + where +
                        " spans fewer than two cycles above the noise; its frequency and "
                        "damping cannot be identified");
    }
    std::string why = "no decaying mode" + where;
    if (options.band_hz)
      why += " between " + fmt(options.band_hz->low) + " and " + fmt(options.band_hz->high) + " Hz";
    if (!outcome.persistent.empty() && peak_method) {
      const auto strongest = std::max_element(outcome.persistent.begin(), outcome.persistent.end(),
                                              [](const IdentifiedMode& a, const IdentifiedMode& b) {
                                                return a.amplitude < b.amplitude;
                                              });
      why += " (the " + std::string(to_string(options.method)) +
             " method reads the oscillation at " + fmt(strongest->frequency_hz) +
             " Hz with damping " + fmt(strongest->damping_ratio) + " ± " +
             fmt(strongest->damping_std) +
             ": no decay it can tell from the noise; auto or nls use every sample)";
    } else if (!outcome.persistent.empty()) {
      const auto strongest = std::max_element(outcome.persistent.begin(), outcome.persistent.end(),
                                              [](const IdentifiedMode& a, const IdentifiedMode& b) {
                                                return a.amplitude < b.amplitude;
                                              });
      why +=
          " (a persistent oscillation at " + fmt(strongest->frequency_hz) + " Hz does not decay)";
    } else if (!fit.components.empty()) {
      const auto strongest = std::max_element(
          fit.components.begin(), fit.components.end(),
          [](const Component& a, const Component& b) { return a.amplitude() < b.amplitude(); });
      why += " (the strongest component, outside the band, is at " + fmt(natural_hz(*strongest)) +
             " Hz)";
    } else if (!peak_note.empty()) {
      why += ": " + peak_note;
    } else {
      why += ": nothing rises above the noise (" + fmt(result.noise_std) + " rms)";
    }
    if (peak_method && !peak_note.empty() && why.find(peak_note) == std::string::npos)
      why += "; " + peak_note;
    return finish(IdentifyStatus::no_decaying_mode, why);
  }
  result.modes = outcome.modes;
  result.status = IdentifyStatus::ok;
  const auto note = [&](const std::string& text) {
    result.message += std::string(result.message.empty() ? "" : "; ") + text;
  };
  if (options.modes > result.modes.size()) {
    note(std::to_string(options.modes) + " modes asked for, " +
         std::to_string(result.modes.size()) + " found");
  }
  if (!peak_note.empty()) note(peak_note);
  if (result.misfit > 3.0) {
    note("the residual is " + fmt(std::round(result.misfit * 10.0) / 10.0) +
         " times the noise floor: the modes are not constant over the window (frequency or "
         "damping drifting with amplitude?); their standard deviations include how much they "
         "vary over it, and a shorter window gives the modes at the start of the decay");
  }
  if (!result.converged) note("the nonlinear fit stopped at its iteration limit");
  return result;
}

}  // namespace

IdentifyResult identify(std::span<const double> time_s, std::span<const double> signal,
                        const IdentifyOptions& options) {
  options.validate();
  check_time(time_s);
  check_series(time_s, signal, "signal");
  return identify_impl(TimeAxis(time_s), signal, options);
}

IdentifyResult identify(std::span<const double> signal, double sample_rate_hz,
                        const IdentifyOptions& options) {
  if (!std::isfinite(sample_rate_hz) || !(sample_rate_hz > 0.0))
    throw InvalidArgument("sample rate " + fmt(sample_rate_hz) + " Hz must be finite and > 0");
  options.validate();
  for (std::size_t i = 0; i < signal.size(); ++i) {
    if (!std::isfinite(signal[i])) {
      throw InvalidData("signal sample " + std::to_string(i) + " is " + fmt(signal[i]) +
                        "; every sample must be finite");
    }
  }
  return identify_impl(TimeAxis(signal.size(), sample_rate_hz), signal, options);
}

std::vector<double> principal_direction(std::span<const std::vector<double>> axes,
                                        std::size_t begin, std::size_t end) {
  if (axes.empty()) throw InvalidData("principal direction of no axes");
  for (std::size_t k = 0; k < axes.size(); ++k) {
    if (axes[k].size() != axes[0].size())
      throw InvalidData("axis " + std::to_string(k) + " has " + std::to_string(axes[k].size()) +
                        " samples, axis 0 has " + std::to_string(axes[0].size()));
  }
  if (!(end > begin + 1) || end > axes[0].size())
    throw InvalidData("principal direction over samples [" + std::to_string(begin) + ", " +
                      std::to_string(end) + ") of " + std::to_string(axes[0].size()));
  const auto k = static_cast<Eigen::Index>(axes.size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(k);
  for (Eigen::Index a = 0; a < k; ++a) {
    for (std::size_t i = begin; i < end; ++i) mean(a) += axes[static_cast<std::size_t>(a)][i];
    mean(a) /= static_cast<double>(end - begin);
  }
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(k, k);
  for (std::size_t i = begin; i < end; ++i) {
    Eigen::VectorXd v(k);
    for (Eigen::Index a = 0; a < k; ++a) v(a) = axes[static_cast<std::size_t>(a)][i] - mean(a);
    cov += v * v.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  Eigen::VectorXd d = eig.eigenvectors().col(k - 1);
  Eigen::Index largest = 0;
  d.cwiseAbs().maxCoeff(&largest);
  if (d(largest) < 0) d = -d;
  return {d.data(), d.data() + k};
}

IdentifyResult identify_principal(std::span<const double> time_s,
                                  std::span<const std::vector<double>> axes,
                                  const IdentifyOptions& options) {
  options.validate();
  check_time(time_s);
  if (axes.empty()) throw InvalidData("no axes to identify");
  for (std::size_t k = 0; k < axes.size(); ++k)
    check_series(time_s, axes[k], "axis " + std::to_string(k));
  const std::size_t n = time_s.size();
  if (n < 16)
    throw InvalidData("the record has " + std::to_string(n) + " samples; at least 16 are needed");
  auto index_at = [&](double time) {
    return static_cast<std::size_t>(std::lower_bound(time_s.begin(), time_s.end(), time) -
                                    time_s.begin());
  };
  const std::size_t b0 = options.start_s ? index_at(*options.start_s) : 0;
  const std::size_t e0 = options.end_s ? std::min(n, index_at(*options.end_s) + 1) : n;
  if (e0 <= b0 + 1) throw InvalidArgument("the window holds no samples of the record");
  // Clipping on any axis ends where the record may be used; the quantisation step is the
  // axes' (the projection keeps it as noise, not as a grid).
  double quantum = options.quantum;
  std::size_t first_valid = b0;
  std::vector<bool> clipped_any(e0 - b0, false);
  for (const auto& axis : axes) {
    const std::span<const double> w(axis.data() + b0, e0 - b0);
    const double q = options.quantum > 0.0 ? options.quantum : detect_quantum(w);
    const auto clipped = clipped_samples(w, options.sensor_range, q);
    for (std::size_t i : clipped) clipped_any[i] = true;
    if (!clipped.empty()) first_valid = std::max(first_valid, b0 + clipped.back() + 1);
    if (options.quantum == 0.0) quantum = std::max(quantum, q);
  }
  if (e0 < first_valid + 16)
    throw InvalidData("the record holds fewer than 16 samples after its last clipped one");
  const std::vector<double> d = principal_direction(axes, first_valid, e0);
  std::vector<double> projected(n - first_valid, 0.0);
  for (std::size_t a = 0; a < axes.size(); ++a)
    for (std::size_t i = first_valid; i < n; ++i) projected[i - first_valid] += d[a] * axes[a][i];
  // The projection from the last clipped sample on is identified like a single axis (the
  // start of the decay found in it as usual); indices are then referred back to the input.
  IdentifyOptions o = options;
  o.sensor_range = 0.0;
  o.quantum = quantum;
  IdentifyResult r = identify(time_s.subspan(first_valid), projected, o);
  r.segment.begin += first_valid;
  r.segment.end += first_valid;
  r.clipped_samples =
      static_cast<std::size_t>(std::count(clipped_any.begin(), clipped_any.end(), true));
  r.direction = d;
  return r;
}

std::vector<Stop> find_stops(std::span<const double> time_s,
                             std::span<const std::vector<double>> joints,
                             const StopOptions& options) {
  options.validate();
  check_time(time_s);
  if (joints.empty()) throw InvalidData("no joint commands to find stops in");
  for (std::size_t j = 0; j < joints.size(); ++j)
    check_series(time_s, joints[j], "joint " + std::to_string(j) + " command");
  const std::size_t n = time_s.size();
  std::vector<bool> moving(n > 0 ? n - 1 : 0, false);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double dt = time_s[i + 1] - time_s[i];
    for (const auto& q : joints)
      moving[i] = moving[i] || std::abs(q[i + 1] - q[i]) / dt > options.speed_threshold_rad_s;
  }
  std::vector<Stop> stops;
  for (std::size_t i = 0; i + 1 < moving.size(); ++i) {
    if (!(moving[i] && !moving[i + 1])) continue;
    const std::size_t index = i + 1;  // first sample of the rest
    std::size_t k = index;
    while (k < moving.size() && !moving[k]) ++k;
    const std::size_t end_index = k < moving.size() ? k + 1 : n;
    if (time_s[end_index - 1] - time_s[index] >= options.min_rest_s)
      stops.push_back({index, time_s[index], end_index, time_s[end_index - 1]});
  }
  return stops;
}

std::vector<IdentifyResult> identify_stops(std::span<const double> time_s,
                                           std::span<const double> signal,
                                           std::span<const std::vector<double>> joints,
                                           const IdentifyOptions& options,
                                           const StopOptions& stop_options) {
  options.validate();
  check_series(time_s, signal, "signal");
  std::vector<IdentifyResult> out;
  for (const Stop& s : find_stops(time_s, joints, stop_options)) {
    // The rest after the stop is the record the decay is found in: the commands bound it,
    // the signal says where in it the arm's own motion (the servo's lag, its settling) ends.
    const double from = std::max(s.time_s, options.start_s.value_or(s.time_s));
    const double to = std::min(s.end_s, options.end_s.value_or(s.end_s));
    const auto at = [&](double time) {
      return static_cast<std::size_t>(std::lower_bound(time_s.begin(), time_s.end(), time) -
                                      time_s.begin());
    };
    const std::size_t begin = at(from), end = std::min(time_s.size(), at(to) + 1);
    if (!(to > from) || end < begin + 16) {
      IdentifyResult r;
      r.method = options.method;
      r.status = IdentifyStatus::too_few_cycles;
      r.segment = {from, std::max(from, to), begin, std::max(begin, end)};
      r.message = "the rest after the stop at " + fmt(s.time_s) + " s, " + fmt(from) + " .. " +
                  fmt(to) + " s, holds fewer than 16 samples";
      out.push_back(std::move(r));
      continue;
    }
    IdentifyOptions o = options;
    o.end_s.reset();
    if (options.start_s && *options.start_s > s.time_s)
      o.start_s = from;  // as given: exact
    else
      o.start_s.reset();
    IdentifyResult r =
        identify(time_s.subspan(begin, end - begin), signal.subspan(begin, end - begin), o);
    r.segment.begin += begin;
    r.segment.end += begin;
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<IdentifiedMode> cramer_rao_bound(std::span<const IdentifiedMode> modes,
                                             double sample_rate_hz, std::size_t samples,
                                             double noise_std, bool unknown_offset) {
  if (!std::isfinite(sample_rate_hz) || !(sample_rate_hz > 0.0))
    throw InvalidArgument("sample rate " + fmt(sample_rate_hz) + " Hz must be finite and > 0");
  if (!std::isfinite(noise_std) || !(noise_std > 0.0))
    throw InvalidArgument("noise standard deviation " + fmt(noise_std) + " must be finite and > 0");
  if (modes.empty()) throw InvalidArgument("the Cramér–Rao bound needs at least one mode");
  if (samples < 1 + 4 * modes.size() + 1)
    throw InvalidArgument(std::to_string(samples) + " samples are too few for " +
                          std::to_string(modes.size()) + " modes");
  Samples s;
  s.rate_hz = sample_rate_hz;
  for (std::size_t i = 0; i < samples; ++i) {
    s.tau.push_back(static_cast<double>(i) / sample_rate_hz);
    s.y.push_back(0.0);
  }
  std::vector<Component> comps;
  for (std::size_t k = 0; k < modes.size(); ++k) {
    const IdentifiedMode& m = modes[k];
    Mode{m.frequency_hz, m.damping_ratio}.validate("mode " + std::to_string(k));
    if (!std::isfinite(m.amplitude) || !(m.amplitude > 0.0))
      throw InvalidArgument("amplitude " + fmt(m.amplitude) + " of mode " + std::to_string(k) +
                            " must be finite and > 0");
    const double wn = 2.0 * kPi * m.frequency_hz;
    comps.push_back({m.damping_ratio * wn, wn * std::sqrt(1.0 - m.damping_ratio * m.damping_ratio),
                     m.amplitude * std::cos(m.phase_rad), -m.amplitude * std::sin(m.phase_rad)});
  }
  Eigen::MatrixXd cov =
      detail::model_covariance(s, 0.0, comps, noise_std * noise_std, unknown_offset);
  if (cov.size() == 0) throw InvalidArgument("the Fisher information of these modes is singular");
  std::vector<IdentifiedMode> out;
  for (std::size_t k = 0; k < modes.size(); ++k) {
    IdentifiedMode m = to_mode(comps[k], block_of(cov, k), 1.0, noise_std);
    m.frequency_hz = modes[k].frequency_hz;
    m.damping_ratio = modes[k].damping_ratio;
    m.amplitude = modes[k].amplitude;
    m.phase_rad = modes[k].phase_rad;
    out.push_back(m);
  }
  return out;
}

}  // namespace settle
