#include "settle/shaper.hpp"

#include <algorithm>
#include <cmath>

#include "settle/error.hpp"

namespace settle {

std::string Impulse::to_string() const {
  return "Impulse{" + format_number(time_s) + ", " + format_number(amplitude) + "}";
}

double Shaper::duration_s() const {
  return impulses.empty() ? 0.0 : impulses.back().time_s;
}

bool Shaper::is_positive() const {
  return std::all_of(impulses.begin(), impulses.end(),
                     [](const Impulse& i) { return i.amplitude >= 0.0; });
}

void Shaper::validate() const {
  // The messages are built only on failure: a valid shaper is checked without allocating.
  auto what = [&] { return "shaper '" + name + "'"; };
  if (impulses.empty()) throw InvalidArgument(what() + " has no impulses; it needs at least one");
  if (!std::isfinite(sample_rate_hz) || sample_rate_hz < 0.0) {
    throw InvalidArgument("sample rate " + format_number(sample_rate_hz) + " Hz of " + what() +
                          " must be finite and ≥ 0 (0 = continuous)");
  }
  double sum = 0.0;
  for (std::size_t i = 0; i < impulses.size(); ++i) {
    const Impulse& p = impulses[i];
    auto which = [&] { return "impulse " + std::to_string(i) + " of " + what(); };
    if (!std::isfinite(p.time_s) || !std::isfinite(p.amplitude)) {
      throw InvalidArgument(which() + " is not finite: " + p.to_string());
    }
    if (i == 0 && p.time_s != 0.0) {
      throw InvalidArgument(which() + " is at " + format_number(p.time_s) + " s; it must be at 0");
    }
    if (i > 0 && !(p.time_s > impulses[i - 1].time_s)) {
      throw InvalidArgument(which() + " at " + format_number(p.time_s) +
                            " s does not come after the previous one");
    }
    if (sample_rate_hz > 0.0) {
      const double k = p.time_s * sample_rate_hz;
      if (std::abs(k - std::round(k)) > 1e-9 * std::max(1.0, k)) {
        throw InvalidArgument(which() + " at " + format_number(p.time_s) +
                              " s is not on the grid of " + format_number(sample_rate_hz) + " Hz");
      }
    }
    sum += p.amplitude;
  }
  if (std::abs(sum - 1.0) > 1e-9) {
    throw InvalidArgument("amplitudes of " + what() + " sum to " + format_number(sum) +
                          "; they must sum to 1");
  }
  for (std::size_t i = 0; i < modes.size(); ++i) {
    // Mode::validate's own conditions, so that its message is built only for a bad mode.
    const Mode& m = modes[i];
    if (!(std::isfinite(m.frequency_hz) && m.frequency_hz > 0.0 && std::isfinite(m.damping_ratio) &&
          m.damping_ratio >= 0.0 && m.damping_ratio < 1.0)) {
      m.validate(what() + " mode " + std::to_string(i));
    }
  }
}

std::string Shaper::to_string() const {
  std::string s = "Shaper{\"" + name + "\", {";
  for (std::size_t i = 0; i < modes.size(); ++i) s += (i ? ", " : "") + modes[i].to_string();
  s += "}, {";
  for (std::size_t i = 0; i < impulses.size(); ++i) s += (i ? ", " : "") + impulses[i].to_string();
  s += "}, " + format_number(sample_rate_hz) + "}";
  return s;
}

Shaper make_shaper(std::string name, std::vector<Mode> modes, std::vector<Impulse> impulses,
                   double sample_rate_hz) {
  // The designs hand their impulses in order; sorting only when needed spares stable_sort's
  // buffer (the result is the same).
  auto earlier = [](const Impulse& a, const Impulse& b) { return a.time_s < b.time_s; };
  if (!std::is_sorted(impulses.begin(), impulses.end(), earlier)) {
    std::stable_sort(impulses.begin(), impulses.end(), earlier);
  }
  std::vector<Impulse> merged;
  merged.reserve(impulses.size());
  for (const Impulse& p : impulses) {
    if (!merged.empty() && std::abs(p.time_s - merged.back().time_s) < 1e-12) {
      merged.back().amplitude += p.amplitude;
    } else {
      merged.push_back(p);
    }
  }
  // Impulses cancelled exactly by merging carry nothing; dropping them keeps the list minimal.
  std::erase_if(merged, [](const Impulse& p) { return p.amplitude == 0.0; });
  if (!merged.empty()) {
    const double t0 = merged.front().time_s;
    for (Impulse& p : merged) p.time_s -= t0;
    if (sample_rate_hz > 0.0) {
      // Snap to the exact grid value so later arithmetic sees k / rate, not accumulated error.
      for (Impulse& p : merged) p.time_s = std::round(p.time_s * sample_rate_hz) / sample_rate_hz;
    }
  }
  Shaper shaper{std::move(name), std::move(modes), std::move(merged), sample_rate_hz};
  shaper.validate();
  return shaper;
}

std::complex<double> vibration_vector(std::span<const Impulse> impulses, const Mode& mode) {
  if (impulses.empty()) return {0.0, 0.0};
  const double sigma = mode.damping_ratio * mode.omega_rad_s();
  const double wd = mode.damped_omega_rad_s();
  const double tn = impulses.back().time_s;
  std::complex<double> sum{0.0, 0.0};
  for (const Impulse& p : impulses) {
    const double dt = p.time_s - tn;  // ≤ 0, so the exponential never overflows
    sum += p.amplitude * std::exp(sigma * dt) *
           std::complex<double>(std::cos(wd * dt), std::sin(wd * dt));
  }
  return sum;
}

double residual_vibration(std::span<const Impulse> impulses, const Mode& mode) {
  return std::abs(vibration_vector(impulses, mode));
}

double residual_vibration(const Shaper& shaper, const Mode& mode) {
  return residual_vibration(std::span<const Impulse>(shaper.impulses), mode);
}

Shaper convolve(const Shaper& a, const Shaper& b) {
  std::vector<Impulse> out;
  out.reserve(a.impulses.size() * b.impulses.size());
  for (const Impulse& p : a.impulses) {
    for (const Impulse& q : b.impulses)
      out.push_back({p.time_s + q.time_s, p.amplitude * q.amplitude});
  }
  std::vector<Mode> modes = a.modes;
  modes.insert(modes.end(), b.modes.begin(), b.modes.end());
  const double rate = a.sample_rate_hz == b.sample_rate_hz ? a.sample_rate_hz : 0.0;
  // The product of two unit sums is 1 only up to rounding; renormalise so validate() holds.
  double sum = 0.0;
  for (const Impulse& p : out) sum += p.amplitude;
  for (Impulse& p : out) p.amplitude /= sum;
  return make_shaper(a.name + "*" + b.name, std::move(modes), std::move(out), rate);
}

}  // namespace settle
