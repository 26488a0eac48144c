// Closed-form designs (ZV family, MZV), discretisation onto a command-rate grid, and the
// design() dispatcher. The EI family is in design_ei.cpp, SI in design_si.cpp.

#include "settle/design.hpp"

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "design_checks.hpp"
#include "settle/error.hpp"

namespace settle {
namespace {

// K = exp(−ζπ/√(1−ζ²)): the decay of the mode over half a damped period.
double half_period_decay(const Mode& mode) {
  const double z = mode.damping_ratio;
  return std::exp(-z * std::numbers::pi / std::sqrt(1.0 - z * z));
}

}  // namespace

namespace detail {

void check_design_mode(const Mode& mode, double sample_rate_hz) {
  mode.validate("the mode");
  if (mode.frequency_hz < kMinDesignFrequencyHz || mode.frequency_hz > kMaxDesignFrequencyHz) {
    throw InvalidArgument("frequency " + format_number(mode.frequency_hz) +
                          " Hz of the mode must be in [" + format_number(kMinDesignFrequencyHz) +
                          ", " + format_number(kMaxDesignFrequencyHz) + "] Hz");
  }
  if (!std::isfinite(sample_rate_hz) || sample_rate_hz < 0.0) {
    throw InvalidArgument("sample rate " + format_number(sample_rate_hz) +
                          " Hz must be finite and > 0 (or 0 for continuous time)");
  }
  if (sample_rate_hz > 0.0 && mode.frequency_hz >= 0.5 * sample_rate_hz) {
    throw InvalidArgument("mode frequency " + format_number(mode.frequency_hz) +
                          " Hz is at or above the Nyquist frequency " +
                          format_number(0.5 * sample_rate_hz) + " Hz of the " +
                          format_number(sample_rate_hz) +
                          " Hz command rate: that rate cannot represent it; "
                          "command faster or shape a lower mode");
  }
}

void check_vtol(double vtol, std::string_view who) {
  if (!std::isfinite(vtol) || vtol < kMinVtol || vtol >= 1.0) {
    throw InvalidArgument(std::string(who) + ": vibration tolerance " + format_number(vtol) +
                          " must be in [" + format_number(kMinVtol) +
                          ", 1) (below that a design cannot be verified in double precision)");
  }
}

}  // namespace detail

namespace {

// The size of each kind's single-mode design: its impulses, and an upper bound of its
// duration in damped periods of the mode (si: unused).
struct KindSize {
  double impulses = 6.0;
  double periods = 2.0;
};

KindSize kind_size(ShaperKind kind) {
  switch (kind) {
    case ShaperKind::zv:
      return {2, 0.5};
    case ShaperKind::zvd:
    case ShaperKind::mzv:
    case ShaperKind::ei:
      return {3, 1.0};
    case ShaperKind::zvdd:
    case ShaperKind::ei2:
      return {4, 1.5};
    case ShaperKind::zvddd:
    case ShaperKind::ei3:
      return {5, 2.0};
    case ShaperKind::si:
      break;
  }
  return {};
}

Shaper finish(Shaper continuous, const Mode& mode, double sample_rate_hz) {
  if (sample_rate_hz > 0.0) return discretize(continuous, mode, sample_rate_hz);
  return continuous;
}

}  // namespace

std::string_view to_string(ShaperKind kind) {
  switch (kind) {
    case ShaperKind::zv:
      return "zv";
    case ShaperKind::zvd:
      return "zvd";
    case ShaperKind::zvdd:
      return "zvdd";
    case ShaperKind::zvddd:
      return "zvddd";
    case ShaperKind::mzv:
      return "mzv";
    case ShaperKind::ei:
      return "ei";
    case ShaperKind::ei2:
      return "ei2";
    case ShaperKind::ei3:
      return "ei3";
    case ShaperKind::si:
      return "si";
  }
  return "unknown";
}

ShaperKind parse_shaper_kind(std::string_view name) {
  std::string known;
  for (ShaperKind k : kAllShaperKinds) {
    if (to_string(k) == name) return k;
    known += (known.empty() ? "" : ", ") + std::string(to_string(k));
  }
  throw InvalidArgument("unknown shaper '" + std::string(name) + "'; known shapers: " + known);
}

Shaper zv_family(const Mode& mode, int derivative_order, double sample_rate_hz) {
  detail::check_design_mode(mode, sample_rate_hz);
  if (derivative_order < 0 || derivative_order > 16) {
    throw InvalidArgument("derivative order " + std::to_string(derivative_order) +
                          " of the ZV family must be in [0, 16]");
  }
  static const char* const kNames[] = {"zv", "zvd", "zvdd", "zvddd"};
  const std::string name =
      derivative_order < 4 ? kNames[derivative_order]
                           : "zv" + std::string(static_cast<std::size_t>(derivative_order), 'd');
  const int n = derivative_order + 1;
  const double k = half_period_decay(mode);
  const double half = 0.5 * mode.damped_period_s();
  std::vector<Impulse> impulses;
  double binomial = 1.0;
  double sum = 0.0;
  for (int i = 0; i <= n; ++i) {
    impulses.push_back({i * half, binomial * std::pow(k, i)});
    sum += impulses.back().amplitude;
    binomial = binomial * (n - i) / (i + 1);
  }
  for (Impulse& p : impulses) p.amplitude /= sum;  // = (1 + K)^n, summed rather than raised
  return finish(make_shaper(name, {mode}, std::move(impulses)), mode, sample_rate_hz);
}

Shaper zv(const Mode& mode, double sample_rate_hz) {
  return zv_family(mode, 0, sample_rate_hz);
}
Shaper zvd(const Mode& mode, double sample_rate_hz) {
  return zv_family(mode, 1, sample_rate_hz);
}

Shaper mzv(const Mode& mode, double sample_rate_hz) {
  detail::check_design_mode(mode, sample_rate_hz);
  const double z = mode.damping_ratio;
  const double k = std::exp(-0.75 * z * std::numbers::pi / std::sqrt(1.0 - z * z));
  const double td = mode.damped_period_s();
  const double a1 = 1.0 - 1.0 / std::numbers::sqrt2;
  const double a2 = (std::numbers::sqrt2 - 1.0) * k;
  const double a3 = a1 * k * k;
  const double sum = a1 + a2 + a3;
  return finish(
      make_shaper("mzv", {mode}, {{0.0, a1 / sum}, {0.375 * td, a2 / sum}, {0.75 * td, a3 / sum}}),
      mode, sample_rate_hz);
}

Shaper discretize(const Shaper& shaper, const Mode& mode, double sample_rate_hz) {
  shaper.validate();
  if (!(sample_rate_hz > 0.0)) {
    throw InvalidArgument("sample rate " + format_number(sample_rate_hz) +
                          " Hz for discretisation must be finite and > 0");
  }
  detail::check_design_mode(mode, sample_rate_hz);
  // Sample indices become integers: a shaper that spans more samples than a command stream
  // could hold (or than a long long counts) is refused before the cast.
  const double span = shaper.duration_s() * sample_rate_hz;
  if (!(span <= kMaxShaperSamples)) {
    throw InvalidArgument("shaper '" + shaper.name + "' lasts " +
                          format_number(shaper.duration_s()) + " s, " + format_number(span) +
                          " samples at " + format_number(sample_rate_hz) +
                          " Hz; a shaper on a command grid spans at most " +
                          format_number(kMaxShaperSamples) + " samples");
  }
  const double h = 1.0 / sample_rate_hz;
  const double sigma = mode.damping_ratio * mode.omega_rad_s();
  const double wd = mode.damped_omega_rad_s();
  // Vibration vector of a unit impulse one sample later, relative to the earlier sample.
  const std::complex<double> w = std::exp(std::complex<double>(sigma * h, wd * h));
  // (sample index, amplitude) parts in the order they arise; summed per sample below.
  std::vector<std::pair<long long, double>> parts;
  parts.reserve(2 * shaper.impulses.size());
  for (const Impulse& p : shaper.impulses) {
    const double x = p.time_s * sample_rate_hz;
    const double nearest = std::round(x);
    if (std::abs(x - nearest) <= 1e-9 * std::max(1.0, x)) {
      parts.emplace_back(static_cast<long long>(nearest), p.amplitude);
      continue;
    }
    const double below = std::floor(x);
    const double u = p.time_s - below * h;  // in (0, h)
    // a + b·w = A·e^{(σ + iω_d)u}: both real, so the imaginary part fixes b, the real part a.
    const std::complex<double> c = p.amplitude * std::exp(std::complex<double>(sigma * u, wd * u));
    const double b = c.imag() / w.imag();
    const double a = c.real() - b * w.real();
    parts.emplace_back(static_cast<long long>(below), a);
    parts.emplace_back(static_cast<long long>(below) + 1, b);
  }
  // A stable insertion sort by sample (the parts arrive almost sorted, as the impulses are),
  // then each sample's parts summed in the order they arose.
  for (std::size_t i = 1; i < parts.size(); ++i) {
    for (std::size_t j = i; j > 0 && parts[j - 1].first > parts[j].first; --j) {
      std::swap(parts[j - 1], parts[j]);
    }
  }
  std::vector<Impulse> impulses;
  impulses.reserve(parts.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < parts.size();) {
    const long long k = parts[i].first;
    double a = 0.0;
    for (; i < parts.size() && parts[i].first == k; ++i) a += parts[i].second;
    impulses.push_back({static_cast<double>(k) / sample_rate_hz, a});
    sum += a;
  }
  for (Impulse& p : impulses) p.amplitude /= sum;
  return make_shaper(shaper.name, shaper.modes, std::move(impulses), sample_rate_hz);
}

namespace {

Shaper design_or_throw(const DesignRequest& request) {
  if (request.modes.empty()) throw InvalidArgument("a design needs at least one mode; none given");
  for (const Mode& m : request.modes) detail::check_design_mode(m, request.sample_rate_hz);
  if (request.kind != ShaperKind::si) {
    // The convolution of one shaper per mode multiplies their impulse counts (on a grid,
    // coinciding samples merge): bounded before the work is done.
    const KindSize size = kind_size(request.kind);
    double estimate = std::pow(size.impulses, static_cast<double>(request.modes.size()));
    if (request.sample_rate_hz > 0.0) {
      double span = 0.0;
      for (const Mode& m : request.modes) {
        span += size.periods * m.damped_period_s() * request.sample_rate_hz + 2.0;
      }
      estimate = std::min(estimate, span + 1.0);
    }
    if (estimate > static_cast<double>(kMaxDesignImpulses)) {
      throw InvalidArgument(std::to_string(request.modes.size()) + " modes of " +
                            std::string(to_string(request.kind)) + " make a shaper of up to " +
                            format_number(estimate) + " impulses; a design has at most " +
                            std::to_string(kMaxDesignImpulses) +
                            ": shape fewer modes, or cover them with si");
    }
  }
  if (request.kind == ShaperKind::si) {
    SiSpec spec;
    spec.vtol = request.vtol;
    spec.sample_rate_hz = request.sample_rate_hz;
    if (request.band_hz && request.modes.size() > 1) {
      throw InvalidArgument("an si band (--band-hz) covers one mode; " +
                            std::to_string(request.modes.size()) +
                            " modes were given: give one band or let each mode have f ± " +
                            format_number(100 * request.si_band_fraction) + " %");
    }
    if (!std::isfinite(request.si_band_fraction) || request.si_band_fraction <= 0.0 ||
        request.si_band_fraction >= 1.0) {
      throw InvalidArgument("si band fraction " + format_number(request.si_band_fraction) +
                            " must be in (0, 1)");
    }
    for (const Mode& m : request.modes) {
      SiBand band;
      if (request.band_hz) {
        band.low_hz = request.band_hz->low;
        band.high_hz = request.band_hz->high;
      } else {
        band.low_hz = m.frequency_hz * (1.0 - request.si_band_fraction);
        band.high_hz = m.frequency_hz * (1.0 + request.si_band_fraction);
      }
      band.damping_low = request.damping_range ? request.damping_range->low : m.damping_ratio;
      band.damping_high = request.damping_range ? request.damping_range->high : m.damping_ratio;
      spec.bands.push_back(band);
    }
    Shaper s = si(spec);
    s.modes = request.modes;
    return s;
  }
  auto one = [&](const Mode& m) {
    switch (request.kind) {
      case ShaperKind::zv:
        return zv(m, request.sample_rate_hz);
      case ShaperKind::zvd:
        return zvd(m, request.sample_rate_hz);
      case ShaperKind::zvdd:
        return zv_family(m, 2, request.sample_rate_hz);
      case ShaperKind::zvddd:
        return zv_family(m, 3, request.sample_rate_hz);
      case ShaperKind::mzv:
        return mzv(m, request.sample_rate_hz);
      case ShaperKind::ei:
        return ei(m, request.vtol, request.sample_rate_hz);
      case ShaperKind::ei2:
        return ei2(m, request.vtol, request.sample_rate_hz);
      case ShaperKind::ei3:
        return ei3(m, request.vtol, request.sample_rate_hz);
      case ShaperKind::si:
        break;
    }
    throw InvalidArgument("unhandled shaper kind");
  };
  Shaper result = one(request.modes.front());
  for (std::size_t i = 1; i < request.modes.size(); ++i)
    result = convolve(result, one(request.modes[i]));
  return result;
}

}  // namespace

Outcome<Shaper> try_design(const DesignRequest& request) {
  // The searches inside (SI's length search and its work budget, the EI family's Newton solve)
  // stop from deep in their loops by throwing NoResult; this is the one place that turns it
  // into the status the caller gets.
  try {
    return {design_or_throw(request), {}};
  } catch (const NoResult& e) {
    return {std::nullopt, e.what()};
  }
}

Shaper design(const DesignRequest& request) {
  return try_design(request).take();
}

}  // namespace settle
