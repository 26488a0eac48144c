// Joint trajectories: validation, spline derivation, quintic-Hermite interpolation, exact
// peaks, point-to-point planning and offline shaping (trajectory.hpp).

#include "settle/trajectory.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <string_view>

#include "settle/error.hpp"

namespace settle {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDeg = std::numbers::pi / 180.0;
// Guards against an output that would exhaust memory (a typo'd rate of 1e9 Hz).
constexpr double kMaxShapedValues = 1e8;
// Profile phases shorter than this [s] (a cruise of rounding-error length) are dropped: they
// would give samples closer than the time axis can order.
constexpr double kMinPhase_s = 1e-12;
// Below this interval [s] the Hermite form is ill-conditioned: its acceleration divides the
// rounding error of p1 − p0 (ε|p|) by h², 4e-6 rad/s² at 0.1 ms for |p| ≈ 3 rad. There the
// interval is evaluated as the Taylor polynomial of its start, whose coefficients come from
// the stored derivatives (exact for the constant-jerk phases of a planned profile).
constexpr double kTaylorBelow_s = 1e-4;

std::string list(const std::vector<double>& v) {
  std::string s = "{";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + format_number(v[i]);
  return s + "}";
}

std::string list(const std::vector<std::vector<double>>& v) {
  std::string s = "{";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + list(v[i]);
  return s + "}";
}

std::string list(const std::vector<std::string>& v) {
  std::string s = "{";
  for (std::size_t i = 0; i < v.size(); ++i) s += (i ? ", \"" : "\"") + v[i] + "\"";
  return s + "}";
}

void check_matrix(const std::vector<std::vector<double>>& m, std::size_t joints,
                  std::size_t samples, const std::string& what,
                  const std::vector<std::string>& names) {
  if (m.size() != joints) {
    throw InvalidArgument(what + " has " + std::to_string(m.size()) + " joints; expected " +
                          std::to_string(joints) + " (one per joint name)");
  }
  for (std::size_t j = 0; j < joints; ++j) {
    if (m[j].size() != samples) {
      throw InvalidArgument(what + " of joint '" + names[j] + "' has " +
                            std::to_string(m[j].size()) + " samples; expected " +
                            std::to_string(samples) + " (one per time)");
    }
    for (std::size_t k = 0; k < samples; ++k) {
      if (!std::isfinite(m[j][k])) {
        throw InvalidArgument(what + " of joint '" + names[j] + "' at sample " + std::to_string(k) +
                              " is " + format_number(m[j][k]) + "; it must be finite");
      }
    }
  }
}

void check_times(std::span<const double> t, const std::string& what) {
  for (std::size_t k = 0; k < t.size(); ++k) {
    if (!std::isfinite(t[k])) {
      throw InvalidArgument(what + " " + std::to_string(k) + " is " + format_number(t[k]) +
                            " s; it must be finite");
    }
    if (k > 0 && !(t[k] > t[k - 1])) {
      throw InvalidArgument(what + " " + std::to_string(k) + " (" + format_number(t[k]) +
                            " s) does not come after " + what + " " + std::to_string(k - 1) + " (" +
                            format_number(t[k - 1]) + " s): times must increase strictly");
    }
  }
}

// Velocities and accelerations of the not-a-knot cubic spline through (t, y): the second
// derivatives M solve the usual tridiagonal system, with the two end rows replaced by
// continuity of the third derivative at the second and the second-to-last knot.
void spline_derivatives(const std::vector<double>& t, const std::vector<double>& y,
                        std::vector<double>& v, std::vector<double>& a) {
  const std::size_t m = t.size();
  v.assign(m, 0.0);
  a.assign(m, 0.0);
  if (m == 1) return;
  if (m == 2) {
    const double d = (y[1] - y[0]) / (t[1] - t[0]);
    v = {d, d};
    return;
  }
  const std::size_t n = m - 1;  // intervals
  std::vector<double> h(n), d(n);
  for (std::size_t i = 0; i < n; ++i) {
    h[i] = t[i + 1] - t[i];
    d[i] = (y[i + 1] - y[i]) / h[i];
  }
  if (m == 3) {
    // Not-a-knot with three points is the parabola through them.
    const double c2 = (d[1] - d[0]) / (h[0] + h[1]);  // half the second derivative
    for (std::size_t k = 0; k < 3; ++k) {
      a[k] = 2.0 * c2;
    }
    v[0] = d[0] - c2 * h[0];
    v[1] = d[0] + c2 * h[0];
    v[2] = v[1] + 2.0 * c2 * h[1];
    return;
  }
  // Four or more points: unknowns M_1 … M_{n−1} (at least two); rows i = 1 … n−1: h_{i−1}M_{i−1} +
  // 2(h_{i−1}+h_i)M_i + h_iM_{i+1} = 6(d_i − d_{i−1}), with M_0 = ((h0+h1)M1 − h0 M2)/h1 and M_n
  // likewise substituted.
  const std::size_t r = n - 1;
  std::vector<double> lower(r, 0.0), diag(r, 0.0), upper(r, 0.0), rhs(r, 0.0);
  for (std::size_t i = 1; i <= r; ++i) {
    const std::size_t row = i - 1;
    lower[row] = h[i - 1];
    diag[row] = 2.0 * (h[i - 1] + h[i]);
    upper[row] = h[i];
    rhs[row] = 6.0 * (d[i] - d[i - 1]);
  }
  // Left end: substitute M_0.
  diag[0] += h[0] * (h[0] + h[1]) / h[1];
  upper[0] -= h[0] * h[0] / h[1];
  // Right end: M_n = ((h_{n−1}+h_{n−2})M_{n−1} − h_{n−1}M_{n−2})/h_{n−2}.
  diag[r - 1] += h[n - 1] * (h[n - 1] + h[n - 2]) / h[n - 2];
  lower[r - 1] -= h[n - 1] * h[n - 1] / h[n - 2];
  // Thomas algorithm; the rows are diagonally dominant (|h1² − h0²|/h1 < diag).
  for (std::size_t i = 1; i < r; ++i) {
    const double w = lower[i] / diag[i - 1];
    diag[i] -= w * upper[i - 1];
    rhs[i] -= w * rhs[i - 1];
  }
  std::vector<double> mm(m, 0.0);
  mm[r] = rhs[r - 1] / diag[r - 1];
  for (std::size_t i = r - 1; i >= 1; --i)
    mm[i] = (rhs[i - 1] - upper[i - 1] * mm[i + 1]) / diag[i - 1];
  mm[0] = ((h[0] + h[1]) * mm[1] - h[0] * mm[2]) / h[1];
  mm[n] = ((h[n - 1] + h[n - 2]) * mm[n - 1] - h[n - 1] * mm[n - 2]) / h[n - 2];
  for (std::size_t i = 0; i < n; ++i) v[i] = d[i] - h[i] * (2.0 * mm[i] + mm[i + 1]) / 6.0;
  v[n] = d[n - 1] + h[n - 1] * (mm[n - 1] + 2.0 * mm[n]) / 6.0;
  a = mm;
}

// The quintic Hermite polynomial of one interval in the normalised time s ∈ [0, 1]:
// p(s) = Σ c_k s^k matches position, h·velocity and h²·acceleration at both ends.
struct Quintic {
  std::array<double, 6> c{};
  double h = 1.0;
};

Quintic quintic(double h, double p0, double v0, double a0, double p1, double v1, double a1) {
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
Quintic cubic(double h, double p0, double v0, double p1, double v1) {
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

Value eval(const Quintic& q, double s) {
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

// ---- polynomial extrema on [0, 1] ----

double horner(const double* c, int deg, double s) {
  double r = c[deg];
  for (int k = deg - 1; k >= 0; --k) r = r * s + c[k];
  return r;
}

// Real roots in (0, 1) of Σ c_k s^k (degree ≤ 5): between consecutive roots of the
// derivative the polynomial is monotone, so each sign change brackets exactly one root.
int roots_unit(const double* c, int deg, double* roots) {
  while (deg > 0 && c[deg] == 0.0) --deg;
  if (deg <= 0) return 0;
  if (deg == 1) {
    const double r = -c[0] / c[1];
    if (r > 0.0 && r < 1.0) {
      roots[0] = r;
      return 1;
    }
    return 0;
  }
  std::array<double, 6> d{};
  for (int k = 1; k <= deg; ++k) d[k - 1] = k * c[k];
  std::array<double, 6> crit{};
  const int nc = roots_unit(d.data(), deg - 1, crit.data());
  std::array<double, 8> pts{};
  int np = 0;
  pts[np++] = 0.0;
  for (int i = 0; i < nc; ++i) pts[np++] = crit[i];
  pts[np++] = 1.0;
  int nr = 0;
  for (int i = 0; i + 1 < np; ++i) {
    double lo = pts[i], hi = pts[i + 1];
    double flo = horner(c, deg, lo), fhi = horner(c, deg, hi);
    if (flo == 0.0 && lo > 0.0) {
      roots[nr++] = lo;
      continue;
    }
    if ((flo < 0.0) == (fhi < 0.0) || fhi == 0.0) continue;
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      if (mid <= lo || mid >= hi) break;
      const double fm = horner(c, deg, mid);
      if ((fm < 0.0) == (flo < 0.0)) {
        lo = mid;
        flo = fm;
      } else {
        hi = mid;
      }
    }
    roots[nr++] = 0.5 * (lo + hi);
  }
  return nr;
}

// max over s ∈ [0, 1] of |Σ c_k s^k|.
double max_abs_unit(const double* c, int deg) {
  std::array<double, 6> d{};
  for (int k = 1; k <= deg; ++k) d[k - 1] = k * c[k];
  std::array<double, 6> crit{};
  const int nc = roots_unit(d.data(), deg - 1, crit.data());
  double m = std::max(std::abs(horner(c, deg, 0.0)), std::abs(horner(c, deg, 1.0)));
  for (int i = 0; i < nc; ++i) m = std::max(m, std::abs(horner(c, deg, crit[i])));
  return m;
}

// ---- the normalised point-to-point profile s(τ): 0 → 1, rest to rest ----

struct Piece {
  double start = 0.0;                // τ at the piece's start
  double duration = 0.0;             // > 0
  double s = 0.0, v = 0.0, a = 0.0;  // state at the start
  double jerk = 0.0;
};

struct NormalisedProfile {
  std::vector<Piece> pieces;
  double duration = 0.0;
  bool smooth = false;  // S-curve: the acceleration ends at exactly 0
};

// Fastest rest-to-rest profile over unit distance with speed ≤ vmax, |acceleration| ≤ amax and,
// for the S-curve, |jerk| ≤ jmax.
NormalisedProfile normalised_profile(Profile kind, double vmax, double amax, double jmax) {
  struct Phase {
    double duration, accel, jerk;  // accel: set at the start (trapezoid) or carried (NaN)
  };
  std::vector<Phase> phases;
  if (kind == Profile::trapezoid) {
    double vp = vmax, cruise = 0.0;
    if (vmax * vmax / amax <= 1.0) {
      cruise = (1.0 - vmax * vmax / amax) / vmax;
    } else {
      vp = std::sqrt(amax);  // triangle: accelerate over half the distance
    }
    const double ta = vp / amax;
    phases = {{ta, amax, 0.0}, {cruise, 0.0, 0.0}, {ta, -amax, 0.0}};
  } else {
    // Time to reach speed v from rest and back to zero acceleration.
    auto accel_time = [&](double v) {
      return v >= amax * amax / jmax ? v / amax + amax / jmax : 2.0 * std::sqrt(v / jmax);
    };
    double vp = vmax, cruise = 0.0;
    if (vmax * accel_time(vmax) <= 1.0) {
      cruise = (1.0 - vmax * accel_time(vmax)) / vmax;
    } else {
      // No cruise: solve v·T_a(v) = 1, first with the acceleration limit reached
      // (v²/a + v a/j = 1), else with triangular acceleration (2 v^{3/2}/√j = 1).
      const double r = amax / jmax;
      vp = 0.5 * amax * (-r + std::sqrt(r * r + 4.0 / amax));
      if (vp < amax * amax / jmax) vp = std::cbrt(jmax / 4.0);
    }
    double tj = 0.0, tc = 0.0;
    if (vp >= amax * amax / jmax) {
      tj = amax / jmax;
      tc = vp / amax - tj;
    } else {
      tj = std::sqrt(vp / jmax);
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    phases = {{tj, nan, jmax},  {tc, nan, 0.0}, {tj, nan, -jmax}, {cruise, nan, 0.0},
              {tj, nan, -jmax}, {tc, nan, 0.0}, {tj, nan, jmax}};
  }
  NormalisedProfile p;
  p.smooth = kind == Profile::scurve;
  struct {
    double s = 0.0, v = 0.0, a = 0.0;
  } st;
  double t = 0.0;
  for (const Phase& ph : phases) {
    if (!(ph.duration > kMinPhase_s)) continue;
    if (!std::isnan(ph.accel)) st.a = ph.accel;
    p.pieces.push_back({t, ph.duration, st.s, st.v, st.a, ph.jerk});
    const double d = ph.duration;
    st.s += st.v * d + st.a * d * d / 2 + ph.jerk * d * d * d / 6;
    st.v += st.a * d + ph.jerk * d * d / 2;
    st.a += ph.jerk * d;
    t += d;
  }
  p.duration = t;
  return p;
}

// ---- shaping ----

struct ShiftedSegment {
  std::vector<double> shift_s;    // t_i minus the centring offset
  std::vector<double> amplitude;  // A_i
  double lo = -kInf, hi = kInf;   // the segment's part of the input's time axis
};

double clamp_time(double t, double lo, double hi) {
  return t < lo ? lo : (t > hi ? hi : t);
}

double centroid(const Shaper& s) {
  double c = 0.0;
  for (const Impulse& p : s.impulses) c += p.amplitude * p.time_s;
  return c;
}

std::vector<double> output_times(const JointTrajectory& in, const ShapeOptions& o,
                                 double first_shift, double last_shift) {
  const double begin = in.start_time_s() + first_shift;
  const double end = in.end_time_s() + last_shift;
  const double joints = static_cast<double>(in.joints());
  std::vector<double> times;
  if (o.sample_rate_hz > 0.0) {
    const double rate = o.sample_rate_hz;
    double count = std::ceil((end - begin) * rate);
    if (!(count * joints <= kMaxShapedValues)) {
      throw InvalidArgument("shaping " + format_number(end - begin) + " s at " +
                            format_number(rate) + " Hz would give " + format_number(count + 1) +
                            " samples of " + format_number(joints) +
                            " joints; at most 1e8 values are produced");
    }
    auto k_max = static_cast<long long>(count);
    while (begin + static_cast<double>(k_max) / rate < end) ++k_max;
    times.reserve(static_cast<std::size_t>(k_max) + 1);
    for (long long k = 0; k <= k_max; ++k) times.push_back(begin + static_cast<double>(k) / rate);
    return times;
  }
  const auto& ts = in.time_s;
  if (ts.size() == 1) return ts;  // a single sample at rest: nothing to extend
  // A uniform input continues its own grid t_0 + k h (no accumulated rounding); any other
  // continues at its first and last spacing.
  const bool uniform = is_uniform(in);
  const double h_mean = (ts.back() - ts.front()) / static_cast<double>(ts.size() - 1);
  const double h_first = uniform ? h_mean : ts[1] - ts[0];
  const double h_last = uniform ? h_mean : ts[ts.size() - 1] - ts[ts.size() - 2];
  const double before = first_shift < 0.0 ? std::ceil(-first_shift / h_first) : 0.0;
  const double after = last_shift > 0.0 ? std::ceil(last_shift / h_last) + 1.0 : 0.0;
  if (!((before + after + static_cast<double>(ts.size())) * joints <= kMaxShapedValues)) {
    throw InvalidArgument("shaping would give more than 1e8 values; resample the input first");
  }
  const auto last = static_cast<double>(ts.size() - 1);
  auto grid = [&](double k) { return ts.front() + k * h_mean; };
  for (auto m = static_cast<long long>(before); m >= 1; --m) {
    times.push_back(uniform ? grid(-static_cast<double>(m))
                            : ts.front() - static_cast<double>(m) * h_first);
  }
  times.insert(times.end(), ts.begin(), ts.end());
  for (long long m = 1; times.back() < end; ++m) {
    times.push_back(uniform ? grid(last + static_cast<double>(m))
                            : ts.back() + static_cast<double>(m) * h_last);
  }
  return times;
}

void check_options(const ShapeOptions& o) {
  if (!std::isfinite(o.sample_rate_hz) || o.sample_rate_hz < 0.0) {
    throw InvalidArgument("output sample rate " + format_number(o.sample_rate_hz) +
                          " Hz of shaping must be finite and ≥ 0 (0 = the input's times)");
  }
}

ShapeResult shape_impl(const JointTrajectory& in, std::vector<ShiftedSegment> segs,
                       const ShapeOptions& options) {
  double first_shift = kInf, last_shift = -kInf;
  for (const auto& s : segs) {
    for (double d : s.shift_s) {
      first_shift = std::min(first_shift, d);
      last_shift = std::max(last_shift, d);
    }
  }
  const std::vector<double> times = output_times(in, options, first_shift, last_shift);
  const std::size_t n = in.joints(), m = times.size();
  const Interpolant q(in);

  ShapeResult result;
  result.unshaped = peaks(in);
  result.shaped.velocity_rad_s.assign(n, 0.0);
  result.shaped.acceleration_rad_s2.assign(n, 0.0);
  result.shaped.jerk_rad_s3.assign(n, 0.0);
  std::vector<std::vector<double>> pos(n, std::vector<double>(m)), vel = pos, acc = pos;
  using Location = Interpolant::Location;
  // Per segment: where its reference and each of its impulses read the input at this time.
  struct Reads {
    Location ref;
    std::vector<Location> at;
    std::vector<char> moving;  // the impulse reads inside the segment: its derivatives count
  };
  std::vector<Reads> reads(segs.size());
  for (std::size_t s = 0; s < segs.size(); ++s) {
    reads[s].at.resize(segs[s].shift_s.size());
    reads[s].moving.resize(segs[s].shift_s.size());
  }
  for (std::size_t k = 0; k < m; ++k) {
    const double t = times[k];
    // The reference q(t − D), D the latest delay, makes every term a difference that is
    // exactly zero once the motion has ended, so the last sample is the last input exactly.
    const double ref = t - last_shift;
    const Location ref_at = q.locate(ref);
    for (std::size_t s = 0; s < segs.size(); ++s) {
      const ShiftedSegment& sg = segs[s];
      reads[s].ref = q.locate(clamp_time(ref, sg.lo, sg.hi));
      for (std::size_t i = 0; i < sg.shift_s.size(); ++i) {
        const double tau = t - sg.shift_s[i];
        reads[s].moving[i] = tau >= sg.lo && tau < sg.hi;
        reads[s].at[i] = q.locate(clamp_time(tau, sg.lo, sg.hi));
      }
    }
    for (std::size_t j = 0; j < n; ++j) {
      double y = q.position(j, ref_at), yv = 0.0, ya = 0.0, yj = 0.0;
      for (std::size_t s = 0; s < segs.size(); ++s) {
        const ShiftedSegment& sg = segs[s];
        const double qref = q.position(j, reads[s].ref);
        for (std::size_t i = 0; i < sg.shift_s.size(); ++i) {
          const double a = sg.amplitude[i];
          if (reads[s].moving[i]) {
            const Value v = q.value(j, reads[s].at[i]);
            y += a * (v.p - qref);
            yv += a * v.v;
            ya += a * v.a;
            yj += a * v.j;
          } else {
            y += a * (q.position(j, reads[s].at[i]) - qref);
          }
        }
      }
      pos[j][k] = y;
      vel[j][k] = yv;
      acc[j][k] = ya;
      result.shaped.velocity_rad_s[j] = std::max(result.shaped.velocity_rad_s[j], std::abs(yv));
      result.shaped.acceleration_rad_s2[j] =
          std::max(result.shaped.acceleration_rad_s2[j], std::abs(ya));
      result.shaped.jerk_rad_s3[j] = std::max(result.shaped.jerk_rad_s3[j], std::abs(yj));
    }
  }
  result.trajectory = make_trajectory(in.joint_names, times, std::move(pos), std::move(vel),
                                      std::move(acc), in.interpolation);
  auto within = [](const std::vector<double>& after, const std::vector<double>& before) {
    for (std::size_t j = 0; j < after.size(); ++j) {
      if (after[j] > before[j] * (1.0 + 1e-9) + 1e-12) return false;
    }
    return true;
  };
  result.within_unshaped_peaks =
      within(result.shaped.velocity_rad_s, result.unshaped.velocity_rad_s) &&
      within(result.shaped.acceleration_rad_s2, result.unshaped.acceleration_rad_s2) &&
      within(result.shaped.jerk_rad_s3, result.unshaped.jerk_rad_s3);
  return result;
}

ShiftedSegment shifted(const Shaper& s, bool centre) {
  ShiftedSegment out;
  const double offset = centre ? centroid(s) : 0.0;
  for (const Impulse& p : s.impulses) {
    out.shift_s.push_back(p.time_s - offset);
    out.amplitude.push_back(p.amplitude);
  }
  return out;
}

}  // namespace

// ---- JointTrajectory ----

void JointTrajectory::validate() const {
  const std::size_t n = joint_names.size();
  if (n == 0) throw InvalidArgument("a trajectory needs at least one joint; it has none");
  for (std::size_t j = 0; j < n; ++j) {
    const std::string& name = joint_names[j];
    if (name.empty()) throw InvalidArgument("name of joint " + std::to_string(j) + " is empty");
    // A name is a CSV column header: it must survive being written and read back.
    if (name.find_first_of(",\n\r") != std::string::npos || name.front() == '#' ||
        name.front() == ' ' || name.back() == ' ' || name.front() == '\t' || name.back() == '\t') {
      throw InvalidArgument("name of joint " + std::to_string(j) +
                            " cannot be a CSV column name (no commas, line breaks, leading '#' "
                            "or surrounding blanks)");
    }
  }
  std::vector<std::string_view> sorted(joint_names.begin(), joint_names.end());
  std::sort(sorted.begin(), sorted.end());
  if (const auto twice = std::adjacent_find(sorted.begin(), sorted.end()); twice != sorted.end()) {
    throw InvalidArgument("two joints are named '" + std::string(*twice) +
                          "': joint names must be unique");
  }
  if (time_s.empty()) throw InvalidArgument("a trajectory needs at least one sample; it has none");
  check_times(time_s, "trajectory time");
  check_matrix(positions_rad, n, time_s.size(), "position", joint_names);
  check_matrix(velocities_rad_s, n, time_s.size(), "velocity", joint_names);
  check_matrix(accelerations_rad_s2, n, time_s.size(), "acceleration", joint_names);
}

std::string_view to_string(Interpolation interpolation) {
  return interpolation == Interpolation::cubic ? "cubic" : "quintic";
}

std::string JointTrajectory::to_string() const {
  return "make_trajectory(" + list(joint_names) + ", " + list(time_s) + ", " + list(positions_rad) +
         ", " + list(velocities_rad_s) + ", " + list(accelerations_rad_s2) +
         ", Interpolation::" + std::string(settle::to_string(interpolation)) + ")";
}

JointTrajectory make_trajectory(std::vector<std::string> joint_names, std::vector<double> time_s,
                                std::vector<std::vector<double>> positions_rad,
                                std::vector<std::vector<double>> velocities_rad_s,
                                std::vector<std::vector<double>> accelerations_rad_s2,
                                Interpolation interpolation) {
  JointTrajectory t;
  t.interpolation = interpolation;
  t.joint_names = std::move(joint_names);
  t.time_s = std::move(time_s);
  t.positions_rad = std::move(positions_rad);
  if (velocities_rad_s.empty() != accelerations_rad_s2.empty()) {
    throw InvalidArgument(
        "give both velocities and accelerations, or neither (then both are derived from the "
        "positions)");
  }
  if (velocities_rad_s.empty()) {
    // Validate what was given before deriving from it, so the message names the real culprit.
    t.velocities_rad_s = t.positions_rad;
    t.accelerations_rad_s2 = t.positions_rad;
    t.validate();
    for (std::size_t j = 0; j < t.joints(); ++j) {
      spline_derivatives(t.time_s, t.positions_rad[j], t.velocities_rad_s[j],
                         t.accelerations_rad_s2[j]);
    }
  } else {
    t.velocities_rad_s = std::move(velocities_rad_s);
    t.accelerations_rad_s2 = std::move(accelerations_rad_s2);
  }
  t.validate();
  return t;
}

std::vector<std::string> default_joint_names(std::size_t joints) {
  std::vector<std::string> names;
  for (std::size_t j = 0; j < joints; ++j) {
    // Appended rather than "J" + to_string(): GCC 12 warns falsely (-Wrestrict) on the latter.
    std::string name = "J";
    name += std::to_string(j + 1);
    names.push_back(std::move(name));
  }
  return names;
}

JointState evaluate(const JointTrajectory& trajectory, double time_s) {
  trajectory.validate();
  if (!std::isfinite(time_s)) {
    throw InvalidArgument("evaluation time " + format_number(time_s) + " s must be finite");
  }
  const Interpolant q(trajectory);
  JointState s;
  const auto where = q.locate(time_s);
  for (std::size_t j = 0; j < trajectory.joints(); ++j) {
    const Value v = q.value(j, where);
    s.position_rad.push_back(v.p);
    s.velocity_rad_s.push_back(v.v);
    s.acceleration_rad_s2.push_back(v.a);
    s.jerk_rad_s3.push_back(v.j);
  }
  return s;
}

JointTrajectory resample(const JointTrajectory& trajectory, std::span<const double> time_s) {
  trajectory.validate();
  if (time_s.empty()) throw InvalidArgument("resampling needs at least one time; none given");
  check_times(time_s, "resampling time");
  const Interpolant q(trajectory);
  const std::size_t n = trajectory.joints();
  std::vector<std::vector<double>> p(n, std::vector<double>(time_s.size())), v = p, a = p;
  for (std::size_t k = 0; k < time_s.size(); ++k) {
    const auto where = q.locate(time_s[k]);
    for (std::size_t j = 0; j < n; ++j) {
      const Value x = q.value(j, where);
      p[j][k] = x.p;
      v[j][k] = x.v;
      a[j][k] = x.a;
    }
  }
  return make_trajectory(trajectory.joint_names, {time_s.begin(), time_s.end()}, std::move(p),
                         std::move(v), std::move(a), trajectory.interpolation);
}

JointTrajectory resample(const JointTrajectory& trajectory, double sample_rate_hz) {
  trajectory.validate();
  if (!std::isfinite(sample_rate_hz) || !(sample_rate_hz > 0.0)) {
    throw InvalidArgument("resampling rate " + format_number(sample_rate_hz) +
                          " Hz must be finite and > 0");
  }
  ShapeOptions o;
  o.sample_rate_hz = sample_rate_hz;
  return resample(trajectory, output_times(trajectory, o, 0.0, 0.0));
}

bool is_uniform(const JointTrajectory& trajectory) {
  const auto& t = trajectory.time_s;
  if (t.size() <= 2) return true;
  const double h = (t.back() - t.front()) / static_cast<double>(t.size() - 1);
  for (std::size_t k = 1; k < t.size(); ++k) {
    if (std::abs((t[k] - t[k - 1]) - h) > 1e-9 * h) return false;
  }
  return true;
}

std::string JointState::to_string() const {
  return "JointState{" + list(position_rad) + ", " + list(velocity_rad_s) + ", " +
         list(acceleration_rad_s2) + ", " + list(jerk_rad_s3) + "}";
}

std::string PlannedPath::to_string() const {
  return "PlannedPath{" + trajectory.to_string() + ", " + list(departure_times_s) + ", " +
         list(arrival_times_s) + "}";
}

std::string SegmentShaper::to_string() const {
  return "SegmentShaper{" + format_number(start_time_s) + ", " + shaper.to_string() + "}";
}

std::string ShapeResult::to_string() const {
  return "ShapeResult{" + trajectory.to_string() + ", " + unshaped.to_string() + ", " +
         shaped.to_string() + ", " + (within_unshaped_peaks ? "true" : "false") + "}";
}

std::string MotionPeaks::to_string() const {
  return "MotionPeaks{" + list(velocity_rad_s) + ", " + list(acceleration_rad_s2) + ", " +
         list(jerk_rad_s3) + "}";
}

MotionPeaks peaks(const JointTrajectory& trajectory) {
  trajectory.validate();
  const Interpolant q(trajectory);
  const std::size_t n = trajectory.joints();
  MotionPeaks p;
  p.velocity_rad_s.assign(n, 0.0);
  p.acceleration_rad_s2.assign(n, 0.0);
  p.jerk_rad_s3.assign(n, 0.0);
  for (std::size_t j = 0; j < n; ++j) {
    for (std::size_t i = 0; i + 1 < trajectory.samples(); ++i) {
      const Quintic pc = q.piece(j, i);
      std::array<double, 5> d1{};
      for (int k = 1; k <= 5; ++k) d1[k - 1] = k * pc.c[k];
      std::array<double, 4> d2{};
      for (int k = 1; k <= 4; ++k) d2[k - 1] = k * d1[k];
      std::array<double, 3> d3{};
      for (int k = 1; k <= 3; ++k) d3[k - 1] = k * d2[k];
      const double h = pc.h;
      p.velocity_rad_s[j] = std::max(p.velocity_rad_s[j], max_abs_unit(d1.data(), 4) / h);
      p.acceleration_rad_s2[j] =
          std::max(p.acceleration_rad_s2[j], max_abs_unit(d2.data(), 3) / (h * h));
      p.jerk_rad_s3[j] = std::max(p.jerk_rad_s3[j], max_abs_unit(d3.data(), 2) / (h * h * h));
    }
  }
  return p;
}

// ---- limits and planning ----

void JointLimits::validate(std::size_t joints) const {
  auto check = [&](const std::vector<double>& v, const char* what, const char* unit,
                   bool optional) {
    if (optional && v.empty()) return;
    if (v.size() != joints) {
      throw InvalidArgument(std::string(what) + " limits have " + std::to_string(v.size()) +
                            " entries; expected one per joint (" + std::to_string(joints) + ")");
    }
    for (std::size_t j = 0; j < v.size(); ++j) {
      if (!std::isfinite(v[j]) || (unit != nullptr && !(v[j] > 0.0))) {
        throw InvalidArgument(std::string(what) + " limit of joint " + std::to_string(j + 1) +
                              " is " + format_number(v[j]) + (unit ? std::string(" ") + unit : "") +
                              "; it must be finite" + (unit ? " and > 0" : ""));
      }
    }
  };
  check(velocity_rad_s, "velocity", "rad/s", false);
  check(acceleration_rad_s2, "acceleration", "rad/s²", false);
  check(jerk_rad_s3, "jerk", "rad/s³", true);
  check(position_min_rad, "lower position", nullptr, true);
  check(position_max_rad, "upper position", nullptr, true);
  if (position_min_rad.empty() != position_max_rad.empty()) {
    throw InvalidArgument("give both lower and upper position limits, or neither");
  }
  for (std::size_t j = 0; j < position_min_rad.size(); ++j) {
    if (!(position_min_rad[j] < position_max_rad[j])) {
      throw InvalidArgument("position limits of joint " + std::to_string(j + 1) + " [" +
                            format_number(position_min_rad[j]) + ", " +
                            format_number(position_max_rad[j]) + "] rad are empty or reversed");
    }
  }
}

std::string JointLimits::to_string() const {
  return "JointLimits{" + list(velocity_rad_s) + ", " + list(acceleration_rad_s2) + ", " +
         list(jerk_rad_s3) + ", " + list(position_min_rad) + ", " + list(position_max_rad) + "}";
}

JointLimits cr16_limits() {
  JointLimits l;
  const double speed_deg_s[6] = {120, 120, 180, 180, 180, 180};
  for (double v : speed_deg_s) {
    l.velocity_rad_s.push_back(v * kDeg);
    l.acceleration_rad_s2.push_back(v / 0.25 * kDeg);
    l.jerk_rad_s3.push_back(v / 0.25 / 0.05 * kDeg);
  }
  const double range_deg[6] = {360, 360, 160, 360, 360, 360};
  for (double r : range_deg) {
    l.position_min_rad.push_back(-r * kDeg);
    l.position_max_rad.push_back(r * kDeg);
  }
  return l;
}

std::string_view to_string(Profile profile) {
  return profile == Profile::trapezoid ? "trapezoid" : "scurve";
}

Profile parse_profile(std::string_view name) {
  if (name == "trapezoid") return Profile::trapezoid;
  if (name == "scurve") return Profile::scurve;
  throw InvalidArgument("unknown profile '" + std::string(name) + "'; known: trapezoid, scurve");
}

std::string PathRequest::to_string() const {
  return "PathRequest{" + list(waypoints_rad) + ", " + limits.to_string() +
         ", Profile::" + std::string(settle::to_string(profile)) + ", " + format_number(dwell_s) +
         ", " + list(dwells_s) + ", " + format_number(start_time_s) + ", " + list(joint_names) +
         "}";
}

PlannedPath plan_path(const PathRequest& r) {
  if (r.waypoints_rad.size() < 2) {
    throw InvalidArgument("a path needs at least 2 waypoints; " +
                          std::to_string(r.waypoints_rad.size()) + " given");
  }
  const std::size_t n = r.waypoints_rad.front().size();
  if (n == 0) throw InvalidArgument("waypoint 0 has no joints");
  for (std::size_t w = 0; w < r.waypoints_rad.size(); ++w) {
    const auto& p = r.waypoints_rad[w];
    if (p.size() != n) {
      throw InvalidArgument("waypoint " + std::to_string(w) + " has " + std::to_string(p.size()) +
                            " joints; waypoint 0 has " + std::to_string(n));
    }
    for (std::size_t j = 0; j < n; ++j) {
      if (!std::isfinite(p[j])) {
        throw InvalidArgument("joint " + std::to_string(j + 1) + " of waypoint " +
                              std::to_string(w) + " is " + format_number(p[j]) +
                              " rad; it must be finite");
      }
    }
  }
  r.limits.validate(n);
  if (r.profile == Profile::scurve && r.limits.jerk_rad_s3.empty()) {
    throw InvalidArgument("the scurve profile needs jerk limits; none given");
  }
  for (std::size_t w = 0; w < r.waypoints_rad.size() && !r.limits.position_min_rad.empty(); ++w) {
    for (std::size_t j = 0; j < n; ++j) {
      const double x = r.waypoints_rad[w][j];
      if (x < r.limits.position_min_rad[j] || x > r.limits.position_max_rad[j]) {
        throw InvalidArgument("joint " + std::to_string(j + 1) + " of waypoint " +
                              std::to_string(w) + " is " + format_number(x / kDeg) +
                              "°; its limits are [" +
                              format_number(r.limits.position_min_rad[j] / kDeg) + ", " +
                              format_number(r.limits.position_max_rad[j] / kDeg) + "]°");
      }
    }
  }
  if (!std::isfinite(r.dwell_s) || r.dwell_s < 0.0) {
    throw InvalidArgument("dwell " + format_number(r.dwell_s) + " s must be finite and ≥ 0");
  }
  if (!r.dwells_s.empty() && r.dwells_s.size() + 2 != r.waypoints_rad.size()) {
    throw InvalidArgument(std::to_string(r.dwells_s.size()) + " dwells for " +
                          std::to_string(r.waypoints_rad.size()) +
                          " waypoints; one per intermediate waypoint (" +
                          std::to_string(r.waypoints_rad.size() - 2) + ") is needed");
  }
  for (std::size_t w = 0; w < r.dwells_s.size(); ++w) {
    if (!std::isfinite(r.dwells_s[w]) || r.dwells_s[w] < 0.0) {
      throw InvalidArgument("dwell " + format_number(r.dwells_s[w]) + " s at waypoint " +
                            std::to_string(w + 1) + " must be finite and ≥ 0");
    }
  }
  // Rest at the waypoint a move starts from (move mv > 0 starts at intermediate waypoint mv).
  auto dwell_before = [&](std::size_t mv) {
    return r.dwells_s.empty() ? r.dwell_s : r.dwells_s[mv - 1];
  };
  if (!std::isfinite(r.start_time_s)) {
    throw InvalidArgument("start time " + format_number(r.start_time_s) + " s must be finite");
  }
  const std::vector<std::string> names =
      r.joint_names.empty() ? default_joint_names(n) : r.joint_names;
  if (names.size() != n) {
    throw InvalidArgument(std::to_string(names.size()) + " joint names for " + std::to_string(n) +
                          " joints");
  }

  // One normalised profile per move, limited by the joint with the least slack in each limit.
  const std::size_t moves = r.waypoints_rad.size() - 1;
  std::vector<NormalisedProfile> profiles(moves);
  PlannedPath out;
  double t = r.start_time_s;
  for (std::size_t mv = 0; mv < moves; ++mv) {
    double vmax = kInf, amax = kInf, jmax = kInf;
    for (std::size_t j = 0; j < n; ++j) {
      const double dist = std::abs(r.waypoints_rad[mv + 1][j] - r.waypoints_rad[mv][j]);
      if (dist == 0.0) continue;
      vmax = std::min(vmax, r.limits.velocity_rad_s[j] / dist);
      amax = std::min(amax, r.limits.acceleration_rad_s2[j] / dist);
      if (r.profile == Profile::scurve) jmax = std::min(jmax, r.limits.jerk_rad_s3[j] / dist);
    }
    if (vmax < kInf) profiles[mv] = normalised_profile(r.profile, vmax, amax, jmax);
    if (mv > 0) t += dwell_before(mv);
    out.departure_times_s.push_back(t);
    t += profiles[mv].duration;
    out.arrival_times_s.push_back(t);
  }
  // One sample at every switching instant: the state at the start of each phase (the
  // acceleration just after it), and the arrival (the acceleration just before it). A
  // departure right at an arrival (no dwell) replaces it: the next move's phase starts there.
  std::vector<double> times;
  std::vector<std::vector<double>> p(n), v(n), a(n);
  auto add = [&](double time, const std::vector<double>& from, const std::vector<double>& to,
                 double s, double sv, double sa, bool at_waypoint) {
    if (!times.empty() && !(time > times.back())) {
      times.pop_back();
      for (std::size_t j = 0; j < n; ++j) {
        p[j].pop_back();
        v[j].pop_back();
        a[j].pop_back();
      }
    }
    times.push_back(time);
    for (std::size_t j = 0; j < n; ++j) {
      const double dist = to[j] - from[j];
      // At a waypoint the position is the waypoint itself, not from + dist·s rounded.
      p[j].push_back(at_waypoint ? (s == 0.0 ? from[j] : to[j]) : from[j] + dist * s);
      v[j].push_back(dist * sv);
      a[j].push_back(dist * sa);
    }
  };
  for (std::size_t mv = 0; mv < moves; ++mv) {
    const auto& from = r.waypoints_rad[mv];
    const auto& to = r.waypoints_rad[mv + 1];
    const NormalisedProfile& prof = profiles[mv];
    const double t0 = out.departure_times_s[mv];
    if (prof.pieces.empty()) {
      add(t0, from, to, 0.0, 0.0, 0.0, true);
    } else {
      for (std::size_t i = 0; i < prof.pieces.size(); ++i) {
        const Piece& pc = prof.pieces[i];
        add(t0 + pc.start, from, to, pc.s, pc.v, pc.a, i == 0);
      }
    }
    const bool last = mv + 1 == moves;
    const bool rests = last || dwell_before(mv + 1) > 0.0;
    double end_accel = 0.0;
    if (!prof.pieces.empty() && !prof.smooth && last) {
      const Piece& pc = prof.pieces.back();
      end_accel = pc.a + pc.jerk * pc.duration;
    }
    if (rests) add(out.arrival_times_s[mv], from, to, 1.0, 0.0, end_accel, true);
  }
  out.trajectory = make_trajectory(
      names, std::move(times), std::move(p), std::move(v), std::move(a),
      r.profile == Profile::trapezoid ? Interpolation::cubic : Interpolation::quintic);
  return out;
}

JointTrajectory plan_move(std::span<const double> from_rad, std::span<const double> to_rad,
                          const JointLimits& limits, Profile profile) {
  PathRequest r;
  r.waypoints_rad = {{from_rad.begin(), from_rad.end()}, {to_rad.begin(), to_rad.end()}};
  r.limits = limits;
  r.profile = profile;
  return plan_path(r).trajectory;
}

// ---- shaping ----

std::string ShapeOptions::to_string() const {
  return "ShapeOptions{" + format_number(sample_rate_hz) + ", " +
         (centre_delay ? "true" : "false") + "}";
}

ShapeResult shape(const JointTrajectory& trajectory, const Shaper& shaper,
                  const ShapeOptions& options) {
  trajectory.validate();
  shaper.validate();
  check_options(options);
  return shape_impl(trajectory, {shifted(shaper, options.centre_delay)}, options);
}

ShapeResult shape(const JointTrajectory& trajectory, std::span<const SegmentShaper> segments,
                  const ShapeOptions& options) {
  trajectory.validate();
  check_options(options);
  if (segments.empty()) throw InvalidArgument("segment shaping needs at least one segment");
  std::vector<ShiftedSegment> segs;
  for (std::size_t s = 0; s < segments.size(); ++s) {
    const SegmentShaper& seg = segments[s];
    if (!std::isfinite(seg.start_time_s)) {
      throw InvalidArgument("start time of segment " + std::to_string(s) + " is " +
                            format_number(seg.start_time_s) + " s; it must be finite");
    }
    if (s > 0 && !(seg.start_time_s > segments[s - 1].start_time_s)) {
      throw InvalidArgument(
          "segment " + std::to_string(s) + " starts at " + format_number(seg.start_time_s) +
          " s, not after segment " + std::to_string(s - 1) + " (" +
          format_number(segments[s - 1].start_time_s) + " s): start times must increase strictly");
    }
    seg.shaper.validate();
    ShiftedSegment sh = shifted(seg.shaper, options.centre_delay);
    sh.lo = s == 0 ? -kInf : seg.start_time_s;
    sh.hi = s + 1 == segments.size() ? kInf : segments[s + 1].start_time_s;
    segs.push_back(std::move(sh));
  }
  return shape_impl(trajectory, std::move(segs), options);
}

}  // namespace settle
