// tune(): every shaper scored by delay and worst-case residual over the mode's uncertainty band.
#include "settle/tune.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "settle/error.hpp"

namespace settle {

namespace {

std::string percent(double v) {
  char b[32];
  std::snprintf(b, sizeof b, v < 0.001 ? "%.2g %%" : "%.1f %%", 100.0 * v);
  return b;
}

std::string fixed(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// Golden-section search for the maximum of V(f) on [a, b] at damping z.
double refine_max(const Shaper& s, double z, double a, double b, double& at_hz) {
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  const auto v = [&](double f) { return residual_vibration(s, Mode{f, z}); };
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  double v1 = v(x1), v2 = v(x2);
  while (b - a > 1e-9 * b) {
    if (v1 < v2) {
      a = x1;
      x1 = x2;
      v1 = v2;
      x2 = a + g * (b - a);
      v2 = v(x2);
    } else {
      b = x2;
      x2 = x1;
      v2 = v1;
      x1 = b - g * (b - a);
      v1 = v(x1);
    }
  }
  at_hz = v1 > v2 ? x1 : x2;
  return std::max(v1, v2);
}

}  // namespace

void TuneOptions::validate() const {
  if (!(margin >= 0.0 && margin <= 0.9))
    throw InvalidArgument("margin " + format_number(margin) + " must be in [0, 0.9]");
  if (!(sigma_factor >= 0.0 && sigma_factor <= 10.0))
    throw InvalidArgument("sigma factor " + format_number(sigma_factor) + " must be in [0, 10]");
  if (!(vtol >= kMinVtol && vtol < 1.0))
    throw InvalidArgument("vtol " + format_number(vtol) + " must be in [" +
                          format_number(kMinVtol) + ", 1)");
  if (!(sample_rate_hz >= 0.0 && std::isfinite(sample_rate_hz)))
    throw InvalidArgument("sample rate " + format_number(sample_rate_hz) +
                          " Hz must be finite and >= 0 (0: continuous time)");
  if (shapers.empty()) throw InvalidArgument("tune needs at least one shaper to compare");
  if (std::set<ShaperKind>(shapers.begin(), shapers.end()).size() != shapers.size())
    throw InvalidArgument("tune's shapers repeat a design");
  if (dampings < 1 || dampings > 101)
    throw InvalidArgument("dampings " + std::to_string(dampings) + " must be in [1, 101]");
  if (points < 3 || points > 1'000'000)
    throw InvalidArgument("points " + std::to_string(points) + " must be in [3, 1000000]");
}

std::string TuneOptions::to_string() const {
  std::string kinds;
  for (ShaperKind k : shapers)
    kinds += (kinds.empty() ? "" : ", ") + std::string("ShaperKind::") +
             std::string(settle::to_string(k));
  return "TuneOptions{" + format_number(margin) + ", " + format_number(sigma_factor) + ", " +
         format_number(vtol) + ", " + format_number(sample_rate_hz) + ", {" + kinds + "}, " +
         std::to_string(dampings) + ", " + std::to_string(points) + "}";
}

WorstResidual worst_residual(const Shaper& shaper, const Range& band_hz, const Range& damping,
                             std::size_t dampings, std::size_t points) {
  if (!(band_hz.low > 0.0 && band_hz.low <= band_hz.high && std::isfinite(band_hz.high)))
    throw InvalidArgument("band " + format_number(band_hz.low) + ":" + format_number(band_hz.high) +
                          " Hz must be positive, finite and low <= high");
  if (!(damping.low >= 0.0 && damping.low <= damping.high && damping.high < 1.0))
    throw InvalidArgument("damping range " + format_number(damping.low) + ":" +
                          format_number(damping.high) + " must lie in [0, 1), low <= high");
  if (dampings < 1 || points < 3)
    throw InvalidArgument("worst_residual needs >= 1 damping and >= 3 points");
  WorstResidual worst{-1.0, band_hz.low, damping.low};
  const double width = band_hz.high - band_hz.low;
  for (std::size_t j = 0; j < dampings; ++j) {
    const double z = dampings == 1
                         ? 0.5 * (damping.low + damping.high)
                         : damping.low + (damping.high - damping.low) * static_cast<double>(j) /
                                             static_cast<double>(dampings - 1);
    std::size_t best = 0;
    double best_v = -1.0;
    for (std::size_t k = 0; k < points; ++k) {
      const double f = k + 1 == points ? band_hz.high
                                       : band_hz.low + width * static_cast<double>(k) /
                                                           static_cast<double>(points - 1);
      const double v = residual_vibration(shaper, Mode{f, z});
      if (v > best_v) {
        best_v = v;
        best = k;
      }
    }
    double at = band_hz.low + width * static_cast<double>(best) / static_cast<double>(points - 1);
    if (width > 0.0 && best > 0 && best + 1 < points) {
      const double step = width / static_cast<double>(points - 1);
      double refined_at = at;
      const double refined = refine_max(shaper, z, at - step, at + step, refined_at);
      if (refined > best_v) {
        best_v = refined;
        at = refined_at;
      }
    }
    if (best_v > worst.residual) worst = {best_v, at, z};
  }
  return worst;
}

TuneResult tune(const Mode& mode, double frequency_std_hz, double damping_std,
                const TuneOptions& options) {
  mode.validate("identified mode");
  options.validate();
  if (!(frequency_std_hz >= 0.0 && std::isfinite(frequency_std_hz)))
    throw InvalidArgument("frequency std " + format_number(frequency_std_hz) +
                          " Hz must be finite and >= 0");
  if (!(damping_std >= 0.0 && std::isfinite(damping_std)))
    throw InvalidArgument("damping std " + format_number(damping_std) + " must be finite and >= 0");
  TuneResult r;
  r.mode = mode;
  r.frequency_std_hz = frequency_std_hz;
  r.damping_std = damping_std;
  r.options = options;
  const double f = mode.frequency_hz;
  const double half = std::max(options.margin * f, options.sigma_factor * frequency_std_hz);
  r.band_hz = {std::max(f - half, 0.05 * f), f + half};
  r.damping = {std::max(0.0, mode.damping_ratio - options.sigma_factor * damping_std),
               std::min(0.99, mode.damping_ratio + options.sigma_factor * damping_std)};
  if (options.sample_rate_hz > 0.0 && !(r.band_hz.high < 0.5 * options.sample_rate_hz))
    throw InvalidArgument("the band " + fixed(r.band_hz.low, 3) + "-" + fixed(r.band_hz.high, 3) +
                          " Hz reaches the Nyquist frequency of the " +
                          format_number(options.sample_rate_hz) +
                          " Hz command rate: a higher rate or a smaller margin is needed");
  for (ShaperKind kind : options.shapers) {
    DesignRequest request;
    request.kind = kind;
    request.modes = {mode};
    request.vtol = options.vtol;
    request.sample_rate_hz = options.sample_rate_hz;
    if (kind == ShaperKind::si) {
      request.band_hz = r.band_hz;
      request.damping_range = r.damping;
    }
    try {
      Outcome<Shaper> designed = try_design(request);
      if (!designed.ok()) {
        r.skipped.push_back(std::string(to_string(kind)) + ": " + designed.message);
        continue;
      }
      TuneCandidate c;
      c.shaper = std::move(*designed.value);
      c.delay_s = c.shaper.duration_s();
      c.worst = worst_residual(c.shaper, r.band_hz, r.damping, options.dampings, options.points);
      c.residual_at_mode = residual_vibration(c.shaper, mode);
      c.meets_vtol = c.worst.residual <= options.vtol * (1.0 + 1e-6);
      r.candidates.push_back(std::move(c));
    } catch (const InvalidArgument& e) {
      // A kind the grid cannot hold (its impulses would span more samples than a design may).
      r.skipped.push_back(std::string(to_string(kind)) + ": " + e.what());
    }
  }
  if (r.candidates.empty())
    throw NoResult("no shaper could be designed for the mode " + mode.to_string() +
                   (r.skipped.empty() ? std::string() : " (" + r.skipped.front() + ")"));
  std::stable_sort(r.candidates.begin(), r.candidates.end(), [](const auto& a, const auto& b) {
    return a.delay_s < b.delay_s || (a.delay_s == b.delay_s && a.worst.residual < b.worst.residual);
  });
  for (TuneCandidate& c : r.candidates) {
    c.pareto = std::none_of(r.candidates.begin(), r.candidates.end(), [&](const TuneCandidate& o) {
      return o.delay_s <= c.delay_s && o.worst.residual <= c.worst.residual &&
             (o.delay_s < c.delay_s || o.worst.residual < c.worst.residual);
    });
  }
  const auto meets = std::find_if(r.candidates.begin(), r.candidates.end(),
                                  [](const TuneCandidate& c) { return c.meets_vtol; });
  const std::string band = fixed(r.band_hz.low, 3) + "-" + fixed(r.band_hz.high, 3) + " Hz";
  const std::string zeta = fixed(r.damping.low, 4) + "-" + fixed(r.damping.high, 4);
  if (meets != r.candidates.end()) {
    r.recommended = static_cast<std::size_t>(meets - r.candidates.begin());
    const TuneCandidate& c = *meets;
    r.reason = c.shaper.name + " (delay " + fixed(c.delay_s, 4) +
               " s) is the shortest design whose residual stays at or below " +
               percent(options.vtol) + " over " + band + " at damping " + zeta + " (worst " +
               percent(c.worst.residual) + " at " + fixed(c.worst.frequency_hz, 3) + " Hz)";
    if (r.recommended > 0) {
      const TuneCandidate& shorter = r.candidates[r.recommended - 1];
      r.reason += "; " + shorter.shaper.name + " is " + fixed(c.delay_s - shorter.delay_s, 4) +
                  " s shorter but leaves " + percent(shorter.worst.residual) + " at " +
                  fixed(shorter.worst.frequency_hz, 3) + " Hz";
    }
    r.reason += ".";
  } else {
    const auto least = std::min_element(
        r.candidates.begin(), r.candidates.end(),
        [](const auto& a, const auto& b) { return a.worst.residual < b.worst.residual; });
    r.recommended = static_cast<std::size_t>(least - r.candidates.begin());
    r.reason = "no design keeps the residual at or below " + percent(options.vtol) + " over " +
               band + " at damping " + zeta + "; " + least->shaper.name + " leaves the least, " +
               percent(least->worst.residual) + " at " + fixed(least->worst.frequency_hz, 3) +
               " Hz (delay " + fixed(least->delay_s, 4) +
               " s): a larger tolerance, a smaller margin or a more precise identification "
               "would let a shaper meet it.";
  }
  return r;
}

}  // namespace settle
