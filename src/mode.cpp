#include "settle/mode.hpp"

#include <cmath>

#include "settle/error.hpp"

namespace settle {

double Mode::damped_omega_rad_s() const {
  return omega_rad_s() * std::sqrt(1.0 - damping_ratio * damping_ratio);
}

double Mode::damped_period_s() const {
  return 2.0 * std::numbers::pi / damped_omega_rad_s();
}

void Mode::validate(std::string_view what) const {
  if (!std::isfinite(frequency_hz) || frequency_hz <= 0.0) {
    throw InvalidArgument("frequency " + format_number(frequency_hz) + " Hz of " +
                          std::string(what) + " must be finite and > 0");
  }
  if (!std::isfinite(damping_ratio) || damping_ratio < 0.0 || damping_ratio >= 1.0) {
    throw InvalidArgument("damping ratio " + format_number(damping_ratio) + " of " +
                          std::string(what) + " must be in [0, 1)");
  }
}

std::string Mode::to_string() const {
  return "Mode{" + format_number(frequency_hz) + ", " + format_number(damping_ratio) + "}";
}

Mode mode_from_omega(double omega_rad_s, double damping_ratio) {
  Mode mode{omega_rad_s / (2.0 * std::numbers::pi), damping_ratio};
  mode.validate("mode given in rad/s");
  return mode;
}

}  // namespace settle
