#pragma once
// Private pieces of the trajectory sources: the interpolant the type (trajectory.cpp) and the
// shaping (trajectory_shape.cpp) evaluate, the output time grid of shaping and resampling, and
// the lists of the to_string() expressions. Not installed, not part of the API.

#include <algorithm>
#include <array>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "settle/trajectory.hpp"

namespace settle::detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();
// Below this interval [s] the Hermite form is ill-conditioned: its acceleration divides the
// rounding error of p1 − p0 (ε|p|) by h², 4e-6 rad/s² at 0.1 ms for |p| ≈ 3 rad. There the
// interval is evaluated as the Taylor polynomial of its start, whose coefficients come from
// the stored derivatives (exact for the constant-jerk phases of a planned profile).
inline constexpr double kTaylorBelow_s = 1e-4;

// "{a, b, …}": the values as a C++ initializer list.
std::string list(const std::vector<double>& v);
std::string list(const std::vector<std::vector<double>>& v);
std::string list(const std::vector<std::string>& v);

// The quintic Hermite polynomial of one interval in the normalised time s ∈ [0, 1]:
// p(s) = Σ c_k s^k matches position, h·velocity and h²·acceleration at both ends.
struct Quintic {
  std::array<double, 6> c{};
  double h = 1.0;
};

inline Quintic quintic(double h, double p0, double v0, double a0, double p1, double v1, double a1) {
  Quintic q;
  q.h = h;
  const double hv0 = h * v0, hv1 = h * v1, h2a0 = h * h * a0, h2a1 = h * h * a1;
  const double dp = p1 - p0 - hv0 - 0.5 * h2a0;
  const double dv = hv1 - hv0 - h2a0;
  const double da = h2a1 - h2a0;
  q.c = {p0,
         hv0,
         0.5 * h2a0,
         10.0 * dp - 4.0 * dv + 0.5 * da,
         -15.0 * dp + 7.0 * dv - da,
         6.0 * dp - 3.0 * dv + 0.5 * da};
  return q;
}

// The cubic Hermite polynomial of one interval (position and h·velocity at both ends), in the
// same form with c4 = c5 = 0.
inline Quintic cubic(double h, double p0, double v0, double p1, double v1) {
  Quintic q;
  q.h = h;
  const double dp = p1 - p0;
  q.c = {p0, h * v0, 3.0 * dp - 2.0 * h * v0 - h * v1, -2.0 * dp + h * v0 + h * v1, 0.0, 0.0};
  return q;
}

// Position and derivatives of a joint at s within an interval.
struct Value {
  double p = 0.0, v = 0.0, a = 0.0, j = 0.0;
};

inline Value eval(const Quintic& q, double s) {
  const auto& c = q.c;
  Value out;
  out.p = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
  const double dp = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])));
  const double ddp = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]));
  const double dddp = 6 * c[3] + s * (24 * c[4] + s * 60 * c[5]);
  out.v = dp / q.h;
  out.a = ddp / (q.h * q.h);
  out.j = dddp / (q.h * q.h * q.h);
  return out;
}

// Evaluates the interpolant of a validated trajectory. A time is located once (binary search)
// and then evaluated for any joint; outside [t_0, t_{M−1}] the trajectory is at rest at its end
// positions, and exactly on a sample it returns the stored values.
class Interpolant {
 public:
  struct Location {
    enum Kind { before, on_sample, inside, after } kind = before;
    std::size_t i = 0;  // sample (on_sample) or interval start (inside)
    double s = 0.0;     // normalised time within the interval (inside)
  };

  explicit Interpolant(const JointTrajectory& t) : t_(t) {}

  [[nodiscard]] Location locate(double time) const {
    const auto& ts = t_.time_s;
    if (time < ts.front()) return {Location::before, 0, 0.0};
    if (time > ts.back()) return {Location::after, ts.size() - 1, 0.0};
    const auto it = std::upper_bound(ts.begin(), ts.end(), time);
    const std::size_t i = static_cast<std::size_t>(it - ts.begin()) - 1;
    if (time == ts[i]) return {Location::on_sample, i, 0.0};
    return {Location::inside, i, (time - ts[i]) / (ts[i + 1] - ts[i])};
  }

  [[nodiscard]] double position(std::size_t j, const Location& l) const {
    switch (l.kind) {
      case Location::before:
        return t_.positions_rad[j].front();
      case Location::after:
        return t_.positions_rad[j].back();
      case Location::on_sample:
        return t_.positions_rad[j][l.i];
      case Location::inside:
        break;
    }
    return eval(piece(j, l.i), l.s).p;
  }

  [[nodiscard]] Value value(std::size_t j, const Location& l) const {
    Value v;
    switch (l.kind) {
      case Location::before:
        v.p = t_.positions_rad[j].front();
        return v;
      case Location::after:
        v.p = t_.positions_rad[j].back();
        return v;
      case Location::on_sample:
        // The stored values, and the jerk of the interval after the sample (0 after the last);
        // a cubic's acceleration is its own, from the interval after (the stored one at the end).
        if (l.i + 1 < t_.time_s.size()) v = eval(piece(j, l.i), 0.0);
        if (t_.interpolation == Interpolation::quintic || l.i + 1 == t_.time_s.size())
          v.a = t_.accelerations_rad_s2[j][l.i];
        v.p = t_.positions_rad[j][l.i];
        v.v = t_.velocities_rad_s[j][l.i];
        return v;
      case Location::inside:
        break;
    }
    return eval(piece(j, l.i), l.s);
  }

  [[nodiscard]] Quintic piece(std::size_t j, std::size_t i) const {
    const auto& ts = t_.time_s;
    const double h = ts[i + 1] - ts[i];
    if (h < kTaylorBelow_s) {
      Quintic q;
      q.h = h;
      const double p0 = t_.positions_rad[j][i], v0 = t_.velocities_rad_s[j][i];
      if (t_.interpolation == Interpolation::cubic) {
        // Constant acceleration (v1 − v0)/h.
        q.c = {p0, h * v0, 0.5 * h * (t_.velocities_rad_s[j][i + 1] - v0), 0.0, 0.0, 0.0};
      } else {
        // Constant jerk (a1 − a0)/h.
        const double a0 = t_.accelerations_rad_s2[j][i], a1 = t_.accelerations_rad_s2[j][i + 1];
        q.c = {p0, h * v0, 0.5 * h * h * a0, h * h * (a1 - a0) / 6.0, 0.0, 0.0};
      }
      return q;
    }
    if (t_.interpolation == Interpolation::cubic) {
      return cubic(ts[i + 1] - ts[i], t_.positions_rad[j][i], t_.velocities_rad_s[j][i],
                   t_.positions_rad[j][i + 1], t_.velocities_rad_s[j][i + 1]);
    }
    return quintic(ts[i + 1] - ts[i], t_.positions_rad[j][i], t_.velocities_rad_s[j][i],
                   t_.accelerations_rad_s2[j][i], t_.positions_rad[j][i + 1],
                   t_.velocities_rad_s[j][i + 1], t_.accelerations_rad_s2[j][i + 1]);
  }

 private:
  const JointTrajectory& t_;
};

// The output times of shaping (ShapeOptions::sample_rate_hz says which) for impulse delays
// between first_shift and last_shift [s], so that the grid covers the whole shaped motion; with
// both 0, resample() at a rate. Throws InvalidArgument when the output would exceed 1e8 values.
std::vector<double> output_times(const JointTrajectory& in, const ShapeOptions& o,
                                 double first_shift, double last_shift);

}  // namespace settle::detail
