// The joint trajectory type: validation, spline derivation, evaluation and resampling of its
// interpolant, exact peaks (trajectory.hpp; planning in trajectory_plan.cpp, shaping in
// trajectory_shape.cpp).

#include <algorithm>
#include <array>
#include <cmath>
#include <string_view>

#include "settle/error.hpp"
#include "settle/trajectory.hpp"
#include "trajectory_detail.hpp"

namespace settle {

namespace detail {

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

}  // namespace detail

namespace {

using detail::Interpolant;
using detail::list;
using detail::output_times;
using detail::Quintic;
using detail::Value;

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

}  // namespace settle
