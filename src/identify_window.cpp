// Stages 1–7 of an identification (identify_detail.hpp): the window the options allow, the
// clipped samples, a uniform grid, the free decay between motions, the band and its
// decimating filter, the start of the decay and the samples the estimators see; and how stage 8
// moves the window's start and end (what the fitted model explains, where it meets the noise).

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <optional>

#include "identify_detail.hpp"
#include "settle/error.hpp"

namespace settle::detail {

namespace {

constexpr double kPi = std::numbers::pi;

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

// Most uniform-grid samples a non-uniform record is resampled to, per sample it has: a
// record with dropped samples has a few more grid points than samples, one with a gap in its
// stamps arbitrarily many.
constexpr double kMaxResampledPerSample = 4.0;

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
      periodogram_noise_std(ub) * std::sqrt(2.0 / (3.0 * static_cast<double>(len)));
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
                              const std::vector<SpectralPeak>& peaks, double fmin_hz,
                              double fmax_hz, double record_s) {
  const DecayRegion whole{0, u.size(), 0};
  const auto narrow = [](const SpectralPeak& p) { return p.width_hz < 0.5 * p.frequency_hz; };
  std::vector<double> candidates;
  const auto collect = [&](const std::vector<SpectralPeak>& list) {
    for (const auto& p : list)
      if (narrow(p) && p.frequency_hz >= fmin_hz && p.frequency_hz <= fmax_hz)
        candidates.push_back(p.frequency_hz);
  };
  collect(peaks);
  if (peaks.empty() || !narrow(peaks.front()))
    collect(spectral_peaks(u, rate, 1.5 / record_s, fmax_hz, true));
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
    const auto held = spectral_peaks(stretch, rate, 1.5 / stretch_s, fmax_hz);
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

}  // namespace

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

double chi2_quantile(double k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3.0);
}

double component_floor(const Component& c, double floor_std, double window_s, double rate_hz) {
  const double bandwidth_hz = std::max(c.sigma / kPi, 1.0 / window_s);
  return floor_std * std::sqrt(std::min(1.0, 2.0 * bandwidth_hz / rate_hz));
}

std::vector<Component> shifted(std::vector<Component> comps, double shift_s) {
  for (Component& c : comps) {
    const std::complex<double> lambda(-c.sigma, c.omega);
    const std::complex<double> amp = std::complex<double>(c.a, -c.b) * std::exp(-lambda * shift_s);
    c.a = amp.real();
    c.b = -amp.imag();
  }
  return comps;
}

Consistency::Consistency(const ModelFit& fit, double grid_rate, double noise_correction) {
  double omega_min = std::numeric_limits<double>::infinity();
  for (const Component& c : fit.components) omega_min = std::min(omega_min, c.omega);
  block =
      static_cast<std::size_t>(std::clamp(std::ceil(0.5 * kPi * grid_rate / omega_min), 3.0, 1e6));
  period = std::max(block, static_cast<std::size_t>(std::round(2.0 * kPi * grid_rate / omega_min)));
  chi2_limit = chi2_quantile(static_cast<double>(block), 3.09);
  var = fit.noise_var;
  mean_var = fit.noise_var * noise_correction / static_cast<double>(period);
}

bool Consistency::power_ok(std::span<const double> r) const {
  double q = 0.0;
  for (double v : r) q += v * v / var;
  return q <= chi2_limit;
}

bool Consistency::mean_ok(std::span<const double> r) const {
  double m = 0.0;
  for (double v : r) m += v;
  m /= static_cast<double>(r.size());
  return m * m <= 16.0 * mean_var;
}

bool allowed_window(const TimeAxis& t, std::span<const double> x, const IdentifyOptions& options,
                    IdentifyResult& result) {
  const std::size_t n = x.size();
  const std::size_t b0 = options.start_s ? t.index_at(*options.start_s) : 0;
  const std::size_t e0 = options.end_s ? std::min(n, t.index_at(*options.end_s) + 1) : n;
  if (e0 <= b0 + 1) {
    throw InvalidArgument("the window " + format_number(options.start_s.value_or(t.front())) +
                          " .. " + format_number(options.end_s.value_or(t.back())) +
                          " s holds no samples of the record (" + format_number(t.front()) +
                          " .. " + format_number(t.back()) + " s)");
  }
  const std::span<const double> xw = x.subspan(b0, e0 - b0);
  result.sample_rate_hz = 1.0 / median_interval(t, b0, e0);
  result.quantum = options.quantum > 0.0 ? options.quantum : detect_quantum(xw);
  result.segment = {t[b0], t[e0 - 1], b0, e0};
  const auto [lo_it, hi_it] = std::minmax_element(xw.begin(), xw.end());
  if (*hi_it - *lo_it <= result.quantum * 1.000001) {
    result.offset = 0.5 * (*lo_it + *hi_it);
    result.status = IdentifyStatus::no_signal;
    result.message = "the signal is constant (" + format_number(result.offset) + ") over " +
                     format_number(t[b0]) + " .. " + format_number(t[e0 - 1]) +
                     " s: nothing vibrates";
    return false;
  }
  return true;
}

std::size_t after_clipping(std::span<const double> x, const IdentifyOptions& options,
                           IdentifyResult& result) {
  const std::size_t b0 = result.segment.begin;
  const std::span<const double> xw = x.subspan(b0, result.segment.end - b0);
  const std::vector<std::size_t> clipped =
      clipped_samples(xw, options.sensor_range, result.quantum);
  result.clipped_samples = clipped.size();
  return clipped.empty() ? b0 : b0 + clipped.back() + 1;
}

UniformRecord uniform_record(const TimeAxis& t, std::span<const double> x, std::size_t first,
                             std::size_t end) {
  UniformRecord r;
  r.first = first;
  r.end = end;
  const double dt_med = median_interval(t, first, end);
  double jitter = 0.0;
  if (t.stamped()) {
    for (std::size_t i = first + 1; i < end; ++i)
      jitter = std::max(jitter, std::abs(t[i] - t[i - 1] - dt_med));
  }
  r.uniform = jitter <= 1e-3 * dt_med;
  if (r.uniform) {
    r.input = x.subspan(first, end - first);
    r.size = r.input.size();
    r.rate = static_cast<double>(end - first - 1) / (t[end - 1] - t[first]);
  } else {
    r.rate = 1.0 / dt_med;
    // A grid far longer than the record means a gap in its stamps: refused, naming the gap,
    // before anything is allocated for it (a 7.2e7 s gap in 0.002 s steps asked for 3.6e10
    // samples).
    const double grid = std::floor((t[end - 1] - t[first]) * r.rate) + 1;
    const double samples = static_cast<double>(end - first);
    if (!(grid <= kMaxResampledPerSample * samples + 64)) {
      std::size_t gap = first + 1;
      for (std::size_t i = first + 1; i < end; ++i)
        if (t[i] - t[i - 1] > t[gap] - t[gap - 1]) gap = i;
      auto g4 = [](double v) {  // 4 significant digits: the message's sizes, not its values
        char b[32];
        std::snprintf(b, sizeof b, "%.4g", v);
        return std::string(b);
      };
      throw InvalidData("time jumps by " + g4(t[gap] - t[gap - 1]) + " s at sample " +
                        std::to_string(gap) + " (" + format_number(t[gap - 1]) + " to " +
                        format_number(t[gap]) + " s), " + g4((t[gap] - t[gap - 1]) / dt_med) +
                        " times the median step of " + g4(dt_med) +
                        " s: a record with gaps that long cannot be put on a uniform grid; "
                        "identify the part before or after the gap (--start-s, --end-s)");
    }
    const auto count = static_cast<std::size_t>(grid);
    r.resampled = resample(t.stamps().subspan(first, end - first), x.subspan(first, end - first),
                           t[first], dt_med, count);
    r.size = r.resampled.size();
  }
  return r;
}

void find_free_decay(const TimeAxis& t, const IdentifyOptions& options, UniformRecord& record) {
  const double rate = record.rate;
  std::span<const double> u0 = record.samples();
  const double fmin = options.band_hz ? options.band_hz->low : 0.0;
  const double fmax_search =
      options.band_hz ? std::min(options.band_hz->high, 0.45 * rate) : 0.45 * rate;
  record.peaks =
      spectral_peaks(u0, rate, 1.5 / (static_cast<double>(u0.size() - 1) / rate), 0.45 * rate);
  if (!options.start_s) {
    const DecayRegion region = find_decay_region(u0, rate, record.peaks, fmin, fmax_search,
                                                 static_cast<double>(u0.size() - 1) / rate);
    if (region.end - region.begin >= 16 && (region.begin > 0 || region.end < u0.size())) {
      if (region.end < u0.size()) {
        record.end =
            record.uniform
                ? record.first + region.end
                : std::min(
                      record.end,
                      t.index_at(t[record.first] + static_cast<double>(region.end) / rate) + 1);
        record.size = region.end;
        u0 = record.samples();
      }
      record.base = region.begin;
      record.earliest = region.earliest;
      record.peaks = spectral_peaks(u0.subspan(record.base), rate,
                                    1.5 / (static_cast<double>(u0.size() - record.base - 1) / rate),
                                    0.45 * rate);
    }
  }
  record.offset = sampled_median(u0.subspan(record.base));
}

Band band_of(const UniformRecord& record, const IdentifyOptions& options) {
  const double rate = record.rate;
  Band band;
  band.low_hz = options.band_hz ? options.band_hz->low : 0.0;
  if (options.band_hz) {
    band.high_hz = std::min(options.band_hz->high, 0.45 * rate);
  } else {
    std::vector<SpectralPeak> ranked = record.peaks;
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
      if (wanted) band.high_hz = std::max(band.high_hz, ranked[i].frequency_hz);
    }
    if (band.high_hz <= 0.0) band.high_hz = 0.45 * rate;
  }
  band.passband_hz = std::min(1.25 * band.high_hz, 0.45 * rate);
  band.report_high_hz = options.band_hz ? options.band_hz->high : band.passband_hz;
  for (const auto& p : record.peaks) {
    if (p.frequency_hz >= band.low_hz && p.frequency_hz <= band.report_high_hz) {
      band.dominant_hz = p.frequency_hz;
      break;
    }
  }
  auto factor =
      static_cast<std::size_t>(std::floor(rate / (options.samples_per_cycle * band.high_hz)));
  if (factor < 2) factor = 1;
  band.decimator = design_decimator(rate, factor, band.passband_hz);
  fit_decimator(band, rate, record.size - record.base);
  return band;
}

void fit_decimator(Band& band, double rate, std::size_t samples) {
  std::size_t factor = band.decimator.factor;
  while (factor >= 2 && band.decimator.taps.size() + 12 * factor > samples) {
    factor /= 2;
    if (factor < 2) factor = 1;
    band.decimator = design_decimator(rate, factor, band.passband_hz);
  }
}

std::size_t decay_start(const UniformRecord& record, const Band& band,
                        const IdentifyOptions& options) {
  const std::span<const double> u0 = record.samples();
  const std::size_t base = record.base;
  const double rate = record.rate;
  const Decimator& dec = band.decimator;
  const std::size_t factor = dec.factor;
  std::size_t skip = base;
  if (!options.start_s) {
    const std::span<const double> ud = u0.subspan(base);
    const double offset0 = record.offset;
    const std::vector<double> smooth =
        dec.taps.size() > 1 ? decimate(ud, dec) : std::vector<double>(ud.begin(), ud.end());
    const double step_rate = rate / static_cast<double>(factor);
    const double w = 2.0 * kPi * (band.dominant_hz > 0.0 ? band.dominant_hz : band.high_hz);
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
  if (u0.size() < skip + std::max<std::size_t>(64, dec.taps.size() + 12 * factor)) skip = base;
  return skip;
}

FitSamples fit_samples(const TimeAxis& t, std::span<const double> x, const UniformRecord& record,
                       const Decimator& dec, std::size_t skip, double quantum) {
  const std::span<const double> u = record.samples().subspan(skip);
  const double rate = record.rate;
  const std::size_t first = record.first, e0 = record.end, factor = dec.factor;
  const double offset0 = record.offset;
  FitSamples s;
  s.skip = skip;
  s.t0 = t[first] + static_cast<double>(skip) / rate;
  s.start = record.uniform ? first + skip : std::min(t.index_at(s.t0 - 1e-9 / rate), e0 - 1);
  s.end = e0;
  s.grid.rate_hz = rate / static_cast<double>(factor);
  s.grid.y = dec.taps.size() > 1 ? decimate(u, dec) : std::vector<double>(u.begin(), u.end());
  for (double& v : s.grid.y) v -= offset0;
  for (std::size_t j = 0; j < s.grid.y.size(); ++j)
    s.grid.tau.push_back((static_cast<double>(j * factor) + static_cast<double>(dec.delay())) /
                         rate);
  s.fitted = s.grid;
  if (!record.uniform && dec.taps.size() == 1) {
    s.fitted.uniform = false;
    s.fitted.tau.clear();
    s.fitted.y.clear();
    for (std::size_t i = s.start; i < e0; ++i) {
      s.fitted.tau.push_back(t[i] - s.t0);
      s.fitted.y.push_back(x[i] - offset0);
    }
  }
  double mean_square = 0.0;
  for (double v : s.fitted.y) mean_square += v * v;
  mean_square /= static_cast<double>(std::max<std::size_t>(1, s.fitted.size()));
  s.noise_floor_var = std::max(quantum * quantum / 12.0 * dec.tap_energy(), 1e-12 * mean_square);
  return s;
}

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

std::size_t trim_front(const Samples& fitted, const ModelFit& fit, std::size_t factor,
                       double noise_correction) {
  if (fit.components.empty() || !(fit.noise_var > 0.0) || !fitted.uniform) return 0;
  const Consistency test(fit, fitted.rate_hz, noise_correction);
  const std::vector<double> r = residuals(fitted, fit.offset, fit.components);
  std::size_t periods = 0;
  while ((periods + 1) * test.period <= r.size() / 4 &&
         !test.mean_ok(std::span<const double>(r).subspan(periods * test.period, test.period)))
    ++periods;
  return periods * test.period * factor;
}

bool end_window(FitSamples& s, const ModelFit& fit, double floor_std, double noise_floor_ratio,
                const TimeAxis& t, const Decimator& dec, double rate) {
  Samples& fitted = s.fitted;
  Samples& grid = s.grid;
  const double window_s = fitted.tau.back() - fitted.tau.front();
  double tau_cut = -1.0;
  bool decaying = false;
  for (const Component& c : fit.components) {
    if (c.sigma <= 0.0) continue;
    decaying = true;
    const double floor = noise_floor_ratio * component_floor(c, floor_std, window_s, grid.rate_hz);
    tau_cut = std::max(tau_cut, std::log(std::max(c.amplitude() / floor, 1.0)) / c.sigma);
  }
  if (!decaying) return false;
  std::size_t cut = 0;
  while (cut < fitted.size() && fitted.tau[cut] <= tau_cut) ++cut;
  const std::size_t min_keep = std::max<std::size_t>(24, 12 * fit.components.size());
  if (cut >= fitted.size() || cut < min_keep || cut > fitted.size() * 9 / 10) return false;
  const double tau_end = fitted.tau[cut - 1];
  fitted.y.resize(cut);
  fitted.tau.resize(cut);
  std::size_t keep_grid = 0;
  while (keep_grid < grid.size() && grid.tau[keep_grid] <= tau_end + 1e-12) ++keep_grid;
  grid.y.resize(keep_grid);
  grid.tau.resize(keep_grid);
  s.end = std::min(s.end, t.index_at(s.t0 + tau_end + static_cast<double>(dec.delay()) / rate) + 1);
  return true;
}

}  // namespace settle::detail
