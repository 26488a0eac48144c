#include "settle/robustness.hpp"

#include <cmath>

#include "settle/error.hpp"

namespace settle {

std::vector<SensitivityPoint> sensitivity_curve(const Shaper& shaper, double damping_ratio,
                                                double from_hz, double to_hz, int points) {
  shaper.validate();
  Mode{1.0, damping_ratio}.validate("sensitivity curve");
  if (!std::isfinite(from_hz) || !std::isfinite(to_hz) || from_hz <= 0.0 || to_hz <= from_hz) {
    throw InvalidArgument("frequency range " + format_number(from_hz) + ".." +
                          format_number(to_hz) + " Hz must satisfy 0 < from < to");
  }
  if (points < 2 || points > kMaxSensitivityPoints) {
    throw InvalidArgument("point count " + std::to_string(points) + " must be in [2, " +
                          std::to_string(kMaxSensitivityPoints) + "]");
  }
  std::vector<SensitivityPoint> curve;
  curve.reserve(static_cast<std::size_t>(points));
  for (int i = 0; i < points; ++i) {
    const double f = from_hz + (to_hz - from_hz) * i / (points - 1);
    curve.push_back({f, residual_vibration(shaper, Mode{f, damping_ratio})});
  }
  return curve;
}

namespace {

// Walks from f_n towards `limit_hz` in small steps until V leaves the tolerance, then bisects
// the crossing. The step is a fraction of the shaper's own scale 1/duration, so no lobe of V
// (whose width in frequency is about 1/duration) can be jumped over.
double band_edge(const Shaper& shaper, const Mode& mode, double threshold, double limit_hz) {
  const double scale = shaper.duration_s() > 0 ? 1.0 / shaper.duration_s() : mode.frequency_hz;
  const double step =
      std::copysign(std::min(scale, mode.frequency_hz) * 2e-3, limit_hz - mode.frequency_hz);
  auto v = [&](double f) { return residual_vibration(shaper, Mode{f, mode.damping_ratio}); };
  double inside = mode.frequency_hz;
  while (true) {
    double next = inside + step;
    if ((step > 0 && next >= limit_hz) || (step < 0 && next <= limit_hz)) return limit_hz;
    if (v(next) > threshold) {
      double outside = next;
      for (int i = 0; i < 60; ++i) {
        const double mid = 0.5 * (inside + outside);
        (v(mid) > threshold ? outside : inside) = mid;
      }
      return 0.5 * (inside + outside);
    }
    inside = next;
  }
}

}  // namespace

InsensitivityBand insensitivity_band(const Shaper& shaper, const Mode& mode, double vtol) {
  shaper.validate();
  mode.validate("insensitivity band");
  if (!std::isfinite(vtol) || vtol <= 0.0 || vtol >= 1.0) {
    throw InvalidArgument("vibration tolerance " + format_number(vtol) + " must be in (0, 1)");
  }
  const double threshold = vtol * (1.0 + 1e-6);
  const double fn = mode.frequency_hz;
  if (residual_vibration(shaper, mode) > threshold) return {fn, fn, 0.0};
  const double low = band_edge(shaper, mode, threshold, fn * 1e-6);
  const double high = band_edge(shaper, mode, threshold, fn * 4.0);
  return {low, high, (high - low) / fn};
}

}  // namespace settle
