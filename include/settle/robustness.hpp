#pragma once
/// \file robustness.hpp
/// How a shaper behaves when the real mode differs from the design mode: the sensitivity
/// curve V(f) and the insensitivity width.

#include <vector>

#include "settle/shaper.hpp"

namespace settle {

/// One point of a sensitivity curve.
struct SensitivityPoint {
  /// Evaluated undamped natural frequency [Hz].
  double frequency_hz = 0.0;
  /// Percentage residual vibration V at that frequency, dimensionless.
  double residual = 0.0;
  friend bool operator==(const SensitivityPoint&, const SensitivityPoint&) = default;
};

/// Most points of a sensitivity curve.
inline constexpr int kMaxSensitivityPoints = 1'000'000;

/// V(f) of `shaper` for a system of damping ratio `damping_ratio` at `points` (2 to
/// kMaxSensitivityPoints) frequencies evenly spaced over [from_hz, to_hz] (0 < from_hz < to_hz).
std::vector<SensitivityPoint> sensitivity_curve(const Shaper& shaper, double damping_ratio,
                                                double from_hz, double to_hz, int points);

/// The band around a mode where the residual vibration stays at or below a tolerance.
struct InsensitivityBand {
  /// Lower edge of the contiguous band containing the mode's frequency [Hz].
  double low_hz = 0.0;
  /// Upper edge [Hz].
  double high_hz = 0.0;
  /// (high − low) / f_n: the insensitivity width, dimensionless (0.4 for EI at V = 5 %).
  double width = 0.0;
  friend bool operator==(const InsensitivityBand&, const InsensitivityBand&) = default;
};

/// The contiguous band of frequencies around `mode.frequency_hz` (at the mode's damping) where
/// V ≤ vtol (humps that touch vtol within 1e-6 relative count as inside). vtol ∈ (0, 1). The
/// band is empty (width 0, both edges at f_n) when V(f_n) > vtol. Searched up to 4 f_n.
InsensitivityBand insensitivity_band(const Shaper& shaper, const Mode& mode, double vtol);

}  // namespace settle
