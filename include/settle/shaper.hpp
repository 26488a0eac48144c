#pragma once
/// \file shaper.hpp
/// Impulse, Shaper and the residual vibration of an impulse sequence (the paper's eq. 8,
/// generalised to any evaluation frequency and damping).

#include <complex>
#include <span>
#include <string>
#include <vector>

#include "settle/mode.hpp"

namespace settle {

/// One impulse of a shaper: amplitude A_i applied at delay t_i.
struct Impulse {
  /// Delay t_i [s] from the first impulse, ≥ 0.
  double time_s = 0.0;
  /// Amplitude A_i, dimensionless; negative only for unity-magnitude style shapers.
  double amplitude = 0.0;

  /// A C++ expression reproducing this value, e.g. `Impulse{0.1758, 0.493}`.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Impulse&, const Impulse&) = default;
};

/// An input shaper: impulses sorted by time, the first at t = 0, amplitudes summing to 1 so
/// the shaped command reaches the same final value.
struct Shaper {
  /// Design name: "zv", "zvd", "zvdd", "zvddd", "mzv", "ei", "ei2", "ei3", "si", a
  /// convolution "a*b", or "custom".
  std::string name = "custom";
  /// The modes the shaper was designed for (empty for a custom impulse list).
  std::vector<Mode> modes;
  /// Impulses, sorted by strictly increasing time, first at 0, ΣA = 1.
  std::vector<Impulse> impulses{{0.0, 1.0}};
  /// Command sample rate [Hz] the impulse times lie on (every t_i = k / rate); 0 when the
  /// shaper is continuous-time.
  double sample_rate_hz = 0.0;

  /// Time of the last impulse [s]: the delay the shaper adds to a move.
  [[nodiscard]] double duration_s() const;
  /// True when every amplitude is ≥ 0 (the shaped command then never exceeds the unshaped
  /// speed and acceleration limits).
  [[nodiscard]] bool is_positive() const;
  /// Throws InvalidArgument unless the impulses are finite, sorted by strictly increasing
  /// time, the first at 0, ΣA = 1 within 1e-9 and, with a sample rate, every time is on the
  /// rate's grid within 1e-9 of a sample.
  void validate() const;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const Shaper&, const Shaper&) = default;
};

/// Builds a shaper from an impulse list: sorts by time, merges impulses closer than 1e-12 s,
/// shifts so the first is at 0, and validates (the amplitudes must already sum to 1).
Shaper make_shaper(std::string name, std::vector<Mode> modes, std::vector<Impulse> impulses,
                   double sample_rate_hz = 0.0);

/// The residual vibration vector of an impulse sequence for a mode, normalised by the
/// response to a single unit impulse at the time of the last impulse:
/// Σ A_i e^{(ζω_n + iω_d)(t_i − t_n)}. Its magnitude is the percentage residual vibration.
std::complex<double> vibration_vector(std::span<const Impulse> impulses, const Mode& mode);

/// Percentage residual vibration V of the impulses for a system with the given mode
/// (the paper's eq. 8; 0 = no vibration, 1 = as much as the unshaped step). Dimensionless.
double residual_vibration(std::span<const Impulse> impulses, const Mode& mode);

/// Percentage residual vibration of a shaper applied to a system with the given mode.
double residual_vibration(const Shaper& shaper, const Mode& mode);

/// The convolution of two shapers (cascading them): suppresses the modes of both. The result
/// is on a sample grid only if both are on the same one.
Shaper convolve(const Shaper& a, const Shaper& b);

}  // namespace settle
