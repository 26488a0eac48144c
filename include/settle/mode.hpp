#pragma once
/// \file mode.hpp
/// Mode: one vibration mode, a validated value type.

#include <numbers>
#include <string>
#include <string_view>

namespace settle {

/// One lightly damped vibration mode: undamped natural frequency and damping ratio.
struct Mode {
  /// Undamped natural frequency f_n [Hz], > 0 and finite.
  double frequency_hz = 1.0;
  /// Damping ratio ζ, dimensionless, in [0, 1).
  double damping_ratio = 0.0;

  /// ω_n = 2π f_n [rad/s].
  [[nodiscard]] double omega_rad_s() const { return 2.0 * std::numbers::pi * frequency_hz; }
  /// Damped natural frequency ω_d = ω_n √(1 − ζ²) [rad/s].
  [[nodiscard]] double damped_omega_rad_s() const;
  /// Damped period T_d = 2π / ω_d [s].
  [[nodiscard]] double damped_period_s() const;

  /// Throws InvalidArgument naming `what` (e.g. "mode 0") unless f_n > 0, finite and
  /// ζ ∈ [0, 1).
  void validate(std::string_view what = "mode") const;

  /// A C++ expression reproducing this value, e.g. `Mode{7.85, 0.01}`.
  [[nodiscard]] std::string to_string() const;

  friend bool operator==(const Mode&, const Mode&) = default;
};

/// Builds a mode from ω_n [rad/s] (the unit the paper's tables use) and ζ; validated.
Mode mode_from_omega(double omega_rad_s, double damping_ratio);

}  // namespace settle
