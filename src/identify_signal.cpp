// Signal processing for identification: FFT, the decimating low-pass filter, spectra.

#include <algorithm>
#include <cmath>
#include <numbers>

#include "identify_detail.hpp"

namespace settle::detail {

namespace {

constexpr double kPi = std::numbers::pi;

std::size_t next_pow2(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1;
  return p;
}

// Modified Bessel function of the first kind, order 0 (power series; converges for the
// arguments a Kaiser window uses, |x| ≤ 20, to full double precision).
double bessel_i0(double x) {
  double sum = 1.0, term = 1.0;
  const double q = 0.25 * x * x;
  for (int k = 1; k < 200; ++k) {
    term *= q / (static_cast<double>(k) * static_cast<double>(k));
    sum += term;
    if (term < 1e-17 * sum) break;
  }
  return sum;
}

// |windowed FFT|² of the mean-removed samples, zero-padded to `pad` times the next power of
// two; also returns Σw² for the noise normalisation. The window is a Hann window, or with
// `decay` its right half (full weight at the start, zero at the end): a free decay tapers
// itself at the start, and a full Hann window would erase a mode that dies out early.
std::vector<double> hann_power(std::span<const double> y, std::size_t pad, double& sum_w2,
                               bool decay = false) {
  const std::size_t n = y.size();
  double mean = 0.0;
  for (double v : y) mean += v;
  mean /= static_cast<double>(n);
  // The work buffer is kept per thread: at the sizes used (up to 2¹⁴ points) a fresh one
  // would be mapped and faulted in by the kernel on every call.
  thread_local std::vector<std::complex<double>> a;
  a.assign(next_pow2(n) * pad, 0.0);
  sum_w2 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double x = (static_cast<double>(i) + 0.5) / static_cast<double>(n);
    const double w = decay ? 0.5 + 0.5 * std::cos(kPi * x) : 0.5 - 0.5 * std::cos(2.0 * kPi * x);
    a[i] = w * (y[i] - mean);
    sum_w2 += w * w;
  }
  fft(a);
  std::vector<double> p(a.size() / 2 + 1);
  for (std::size_t k = 0; k < p.size(); ++k) p[k] = std::norm(a[k]);
  return p;
}

// True when local maximum k of the power spectrum stands out by 3 dB: its power is at least
// twice the higher of the two lowest points between it and the nearest stronger bins on
// either side (its prominence). Ripples on the tail of a strongly damped line do not.
bool prominent(const std::vector<double>& p, std::size_t k) {
  double left = p[k], right = p[k];
  for (std::size_t j = k; j-- > 0 && p[j] <= p[k];) left = std::min(left, p[j]);
  for (std::size_t j = k + 1; j < p.size() && p[j] <= p[k]; ++j) right = std::min(right, p[j]);
  return p[k] >= 2.0 * std::max(left, right);
}

// Local maxima of a power spectrum p (bin spacing df) in [fmin, fmax] that are peaks, strongest
// first; `largest` receives the amplitude √p of the strongest bin in range.
// A peak must stand out of its surroundings by more than noise can make it: its excess over
// the median power within ±max(24 bins (6 to 12 of the record's resolution), a quarter of its
// own frequency) must be 20 times the mean power of a noise bin (the median of the whole
// spectrum over ln 2), and it must be prominent by 3 dB. The tail of a stronger line has no
// maxima of its own, so the only spurious maxima are noise, and a noise bin exceeds its mean
// 20-fold with probability e^{−20} ≈ 2e-9; a weak short-lived mode on the tail of a strong
// one still passes. Only maxima within −40 dB of the strongest bin are examined (the
// callers use −30 dB), which keeps the cost linear for a white-noise record.
// With `weight` (one per bin), the noise test is made on p · weight: a spectrum of the first
// difference, tested in the units of the signal, whose white noise it does not tilt.
std::vector<std::size_t> peak_bins(const std::vector<double>& p, double df, double fmin_hz,
                                   double fmax_hz, double& largest,
                                   const std::vector<double>* weight = nullptr) {
  std::vector<double> all(p.begin() + 1, p.end() - 1);
  if (weight)
    for (std::size_t k = 0; k < all.size(); ++k) all[k] *= (*weight)[k + 1];
  const auto middle = all.begin() + static_cast<std::ptrdiff_t>(all.size() / 2);
  std::nth_element(all.begin(), middle, all.end());
  const double noise = *middle / std::numbers::ln2;
  const auto weight_of = [&](std::size_t k) { return weight ? (*weight)[k] : 1.0; };
  const auto background = [&](std::size_t k) {
    const std::size_t w = std::max<std::size_t>(24, k / 4), lo = k > w ? k - w : 1,
                      hi = std::min(k + w, p.size() - 2);
    // At most 65 evenly spread bins: a median estimate as good as the full one here.
    const std::size_t count = std::min<std::size_t>(hi - lo + 1, 65);
    std::vector<double> around(count);
    for (std::size_t i = 0; i < count; ++i)
      around[i] = p[lo + (count > 1 ? i * (hi - lo) / (count - 1) : 0)];
    const auto mid = around.begin() + static_cast<std::ptrdiff_t>(around.size() / 2);
    std::nth_element(around.begin(), mid, around.end());
    return *mid;
  };
  largest = 0.0;
  for (std::size_t k = 1; k + 1 < p.size(); ++k) {
    const double f = static_cast<double>(k) * df;
    if (f >= fmin_hz && f <= fmax_hz) largest = std::max(largest, std::sqrt(p[k]));
  }
  std::vector<std::size_t> found;
  for (std::size_t k = 1; k + 1 < p.size(); ++k) {
    const double f = static_cast<double>(k) * df;
    if (f < fmin_hz || f > fmax_hz || std::sqrt(p[k]) < 0.01 * largest) continue;
    if (p[k] >= p[k - 1] && p[k] > p[k + 1] && prominent(p, k) &&
        (p[k] - background(k)) * weight_of(k) > 20.0 * noise)
      found.push_back(k);
  }
  std::sort(found.begin(), found.end(), [&](std::size_t a, std::size_t b) { return p[a] > p[b]; });
  return found;
}

}  // namespace

void fft(std::vector<std::complex<double>>& a) {
  const std::size_t n = a.size();
  for (std::size_t i = 1, j = 0; i < n; ++i) {
    std::size_t bit = n >> 1;
    for (; j & bit; bit >>= 1) j ^= bit;
    j ^= bit;
    if (i < j) std::swap(a[i], a[j]);
  }
  // Butterflies in real arithmetic: std::complex's operator* checks for NaN/inf (a call to
  // __muldc3 per product), which made this five times slower. The twiddles of a size are
  // kept per thread; each is exact to rounding (computed directly every 64th, by one
  // rotation in between).
  auto* d = reinterpret_cast<double*>(a.data());
  thread_local std::vector<double> wr, wi;
  if (wr.size() != n / 2) {
    wr.resize(n / 2);
    wi.resize(n / 2);
    const double step = -2.0 * kPi / static_cast<double>(n);
    const double cr = std::cos(step), ci = std::sin(step);
    for (std::size_t k = 0; k < n / 2; ++k) {
      if (k % 64 == 0) {
        wr[k] = std::cos(step * static_cast<double>(k));
        wi[k] = std::sin(step * static_cast<double>(k));
      } else {
        wr[k] = wr[k - 1] * cr - wi[k - 1] * ci;
        wi[k] = wr[k - 1] * ci + wi[k - 1] * cr;
      }
    }
  }
  for (std::size_t len = 2; len <= n; len <<= 1) {
    const std::size_t half = len / 2, stride = n / len;
    for (std::size_t i = 0; i < n; i += len) {
      for (std::size_t k = 0; k < half; ++k) {
        const double c = wr[k * stride], s = wi[k * stride];
        double* u = d + 2 * (i + k);
        double* v = d + 2 * (i + k + half);
        const double vr = v[0] * c - v[1] * s, vi = v[0] * s + v[1] * c;
        v[0] = u[0] - vr;
        v[1] = u[1] - vi;
        u[0] += vr;
        u[1] += vi;
      }
    }
  }
}

std::complex<double> Decimator::gain(std::complex<double> lambda) const {
  std::complex<double> g = 0.0;
  const double c = static_cast<double>(delay());
  for (std::size_t m = 0; m < taps.size(); ++m)
    g += taps[m] * std::exp(lambda * ((static_cast<double>(m) - c) / rate_hz));
  return g;
}

double Decimator::tap_energy() const {
  double s = 0.0;
  for (double h : taps) s += h * h;
  return s;
}

double Decimator::noise_correction() const {
  return 1.0 / (static_cast<double>(factor) * tap_energy());
}

Decimator design_decimator(double rate_hz, std::size_t factor, double passband_hz,
                           double stopband_hz) {
  Decimator d;
  d.factor = factor;
  d.rate_hz = rate_hz;
  const double out_rate = rate_hz / static_cast<double>(factor);
  const bool sharp = stopband_hz > passband_hz && stopband_hz < 0.5 * rate_hz;
  if (factor <= 1 && !sharp) {
    d.taps = {1.0};
    return d;
  }
  // Default: cutoff at the decimated Nyquist frequency, stopband from rate/D − passband: what
  // lies in the transition band aliases only above the passband, so the modes of interest
  // are untouched while the filter stays short (≈ 6 decimated samples), and the noise
  // density in the passband is kept, so the information about the modes is kept too. With a
  // stopband edge, the transition ends there (a longer filter that removes what lies above).
  const double cutoff =
      sharp ? 0.5 * (passband_hz + std::min(stopband_hz, out_rate - passband_hz)) : 0.5 * out_rate;
  const double transition =
      sharp ? std::max(std::min(stopband_hz, out_rate - passband_hz) - passband_hz,
                       0.05 * passband_hz)
            : std::max(out_rate - 2.0 * passband_hz, 0.05 * out_rate);
  const double attenuation_db = 70.0;
  const double beta = 0.1102 * (attenuation_db - 8.7);
  const double dw = 2.0 * kPi * transition / rate_hz;
  auto length = static_cast<std::size_t>(std::ceil((attenuation_db - 7.95) / (2.285 * dw))) + 1;
  if (length % 2 == 0) ++length;
  const double c = 0.5 * static_cast<double>(length - 1);
  const double i0_beta = bessel_i0(beta);
  d.taps.resize(length);
  double sum = 0.0;
  for (std::size_t m = 0; m < length; ++m) {
    const double x = static_cast<double>(m) - c;
    const double arg = 2.0 * cutoff / rate_hz * x;
    const double sinc = x == 0.0 ? 1.0 : std::sin(kPi * arg) / (kPi * arg);
    const double r = x / c;
    const double w = bessel_i0(beta * std::sqrt(std::max(0.0, 1.0 - r * r))) / i0_beta;
    d.taps[m] = sinc * w;
    sum += d.taps[m];
  }
  for (double& h : d.taps) h /= sum;  // unit gain at DC: the offset passes unchanged
  return d;
}

std::vector<double> decimate(std::span<const double> x, const Decimator& d) {
  const std::size_t m = d.taps.size();
  std::vector<double> out;
  if (x.size() < m) return out;
  out.reserve((x.size() - m) / d.factor + 1);
  const Eigen::Map<const Eigen::VectorXd> taps(d.taps.data(), static_cast<Eigen::Index>(m));
  for (std::size_t start = 0; start + m <= x.size(); start += d.factor)
    out.push_back(taps.dot(
        Eigen::Map<const Eigen::VectorXd>(x.data() + start, static_cast<Eigen::Index>(m))));
  return out;
}

std::vector<SpectralPeak> spectral_peaks(std::span<const double> x, double rate_hz, double fmin_hz,
                                         double fmax_hz, bool differentiate) {
  // A coarse look only (which modes are there, how far up the spectrum reaches): averaging
  // blocks down to ~2 kHz and capping the length keeps it cheap for 26.667 kHz records.
  // Bounded by the record's length (a longer block gives no sample at all): the cast stays
  // defined, and the block never 0, for any rate.
  const auto block = static_cast<std::size_t>(std::clamp(
      std::floor(rate_hz / 2048.0), 1.0, static_cast<double>(std::max<std::size_t>(1, x.size()))));
  const double rate0 = rate_hz / static_cast<double>(block);
  std::vector<double> y;
  y.reserve(x.size() / block);
  for (std::size_t i = 0; i + block <= x.size() && y.size() < 32768; i += block) {
    double s = 0.0;
    for (std::size_t k = 0; k < block; ++k) s += x[i + k];
    y.push_back(s / static_cast<double>(block));
  }
  if (differentiate) {
    for (std::size_t i = y.size(); i-- > 1;) y[i] -= y[i - 1];
    if (!y.empty()) y.erase(y.begin());
  }
  std::vector<SpectralPeak> peaks;
  if (y.size() < 8) return peaks;
  double sum_w2 = 0.0;
  const std::vector<double> p = hann_power(y, 2, sum_w2, true);
  const double df = rate0 / static_cast<double>(2 * (p.size() - 1));
  // The first difference multiplies a line at f by 2 sin(π f / rate): divided out, the
  // amplitudes are again those of the signal.
  const auto scale = [&](std::size_t k) {
    return differentiate
               ? 1.0 / std::max(2.0 * std::sin(kPi * static_cast<double>(k) * df / rate0), 1e-12)
               : 1.0;
  };
  std::vector<double> weight;
  if (differentiate) {
    weight.resize(p.size());
    for (std::size_t k = 0; k < p.size(); ++k) weight[k] = scale(k) * scale(k);
  }
  double largest = 0.0;
  for (const std::size_t k :
       peak_bins(p, df, fmin_hz, fmax_hz, largest, differentiate ? &weight : nullptr)) {
    // Full width at half power, less the window's own main lobe (about one bin of the
    // unpadded length): 0 for a line narrower than the resolution.
    std::size_t lo = k, hi = k;
    while (lo > 1 && p[lo] > 0.5 * p[k]) --lo;
    while (hi + 2 < p.size() && p[hi] > 0.5 * p[k]) ++hi;
    const double width =
        std::max(0.0, static_cast<double>(hi - lo) * df - rate0 / static_cast<double>(y.size()));
    peaks.push_back({static_cast<double>(k) * df, std::sqrt(p[k]) * scale(k), width});
  }
  if (largest <= 0.0 || peaks.empty()) return {};
  double top = 0.0;
  for (const auto& pk : peaks) top = std::max(top, pk.relative_amplitude);
  for (auto& pk : peaks) pk.relative_amplitude /= top;
  std::sort(peaks.begin(), peaks.end(), [](const SpectralPeak& a, const SpectralPeak& b) {
    return a.relative_amplitude > b.relative_amplitude;
  });
  if (peaks.size() > 64) peaks.resize(64);
  return peaks;
}

Decimator design_bandpass(double rate_hz, double low_cut_hz, double high_cut_hz,
                          double transition_hz, double attenuation_db) {
  Decimator d;
  d.factor = 1;
  d.rate_hz = rate_hz;
  const double nyquist = 0.5 * rate_hz;
  const bool low = low_cut_hz > 0.0, high = high_cut_hz > 0.0 && high_cut_hz < nyquist;
  if (!low && !high) {
    d.taps = {1.0};
    return d;
  }
  const double beta = attenuation_db > 50.0    ? 0.1102 * (attenuation_db - 8.7)
                      : attenuation_db >= 21.0 ? 0.5842 * std::pow(attenuation_db - 21.0, 0.4) +
                                                     0.07886 * (attenuation_db - 21.0)
                                               : 0.0;
  const double dw = 2.0 * kPi * transition_hz / rate_hz;
  auto length = static_cast<std::size_t>(std::ceil((attenuation_db - 7.95) / (2.285 * dw))) + 1;
  if (length % 2 == 0) ++length;
  const double c = 0.5 * static_cast<double>(length - 1);
  const double i0_beta = bessel_i0(beta);
  const auto lowpass = [&](double cutoff_hz, double x) {
    const double arg = 2.0 * cutoff_hz / rate_hz;
    return x == 0.0 ? arg : std::sin(kPi * arg * x) / (kPi * x);
  };
  d.taps.resize(length);
  for (std::size_t m = 0; m < length; ++m) {
    const double x = static_cast<double>(m) - c;
    const double ideal = (high ? lowpass(high_cut_hz, x) : (x == 0.0 ? 1.0 : 0.0)) -
                         (low ? lowpass(low_cut_hz, x) : 0.0);
    const double r = x / c;
    d.taps[m] = ideal * bessel_i0(beta * std::sqrt(std::max(0.0, 1.0 - r * r))) / i0_beta;
  }
  return d;
}

double periodogram_noise_std(std::span<const double> y) {
  if (y.size() < 8) return 0.0;
  double sum_w2 = 0.0;
  const std::vector<double> p = hann_power(y, 1, sum_w2);
  // For white noise each bin is exponential with mean σ² Σw², so its median is ln 2 times that.
  const std::vector<double> bins(p.begin() + 1, p.end() - 1);
  return std::sqrt(median_of(bins) / (std::numbers::ln2 * sum_w2));
}

std::vector<Component> periodogram_seeds(std::span<const double> y, double rate_hz,
                                         std::size_t max_count, double fmin_hz, double fmax_hz) {
  std::vector<Component> seeds;
  const std::size_t n = y.size();
  if (n < 8) return seeds;
  double sum_w2 = 0.0, largest = 0.0;
  const std::vector<double> p = hann_power(y, 4, sum_w2, true);
  const double df = rate_hz / static_cast<double>(2 * (p.size() - 1));
  const std::vector<std::size_t> found = peak_bins(p, df, fmin_hz, fmax_hz, largest);
  const double duration = static_cast<double>(n) / rate_hz;
  std::vector<double> taken;
  for (const std::size_t k : found) {
    if (seeds.size() >= max_count) break;
    // Within a stronger line's main lobe (1.5 bins of the unpadded length) a maximum is that
    // line's; side lobes further out may become seeds and are pruned by the fit.
    const double fk = static_cast<double>(k) * df;
    if (std::any_of(taken.begin(), taken.end(),
                    [&](double f) { return std::abs(f - fk) < 1.5 / duration; }))
      continue;
    taken.push_back(fk);
    // Parabolic interpolation of log power: the peak frequency to a fraction of a bin.
    const double l0 = std::log(p[k - 1] + 1e-300), l1 = std::log(p[k] + 1e-300),
                 l2 = std::log(p[k + 1] + 1e-300);
    const double den = l0 - 2.0 * l1 + l2;
    const double shift = den < 0.0 ? std::clamp(0.5 * (l0 - l2) / den, -0.5, 0.5) : 0.0;
    const double f = (static_cast<double>(k) + shift) * df;
    // Half-power width minus the window's own (about one bin of the unpadded length for the
    // half Hann window): for a Lorentzian line the full width at half power is σ/π [Hz].
    std::size_t lo = k, hi = k;
    while (lo > 1 && p[lo] > 0.5 * p[k]) --lo;
    while (hi + 2 < p.size() && p[hi] > 0.5 * p[k]) ++hi;
    const double width = static_cast<double>(hi - lo) * df - 1.0 / duration;
    const double sigma = kPi * std::max(width, 0.5 / duration);
    seeds.push_back({sigma, 2.0 * kPi * f, 0.0, 0.0});
  }
  return seeds;
}

}  // namespace settle::detail
