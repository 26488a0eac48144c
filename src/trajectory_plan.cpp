// Planning (trajectory.hpp): joint limits, the normalised rest-to-rest profiles (trapezoid and
// S-curve) and paths through waypoints with stops.

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string_view>

#include "settle/error.hpp"
#include "settle/trajectory.hpp"
#include "trajectory_detail.hpp"

namespace settle {
namespace {

using detail::kInf;
using detail::list;

constexpr double kDeg = std::numbers::pi / 180.0;
// Profile phases shorter than this [s] (a cruise of rounding-error length) are dropped: they
// would give samples closer than the time axis can order.
constexpr double kMinPhase_s = 1e-12;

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

}  // namespace

std::string PlannedPath::to_string() const {
  return "PlannedPath{" + trajectory.to_string() + ", " + list(departure_times_s) + ", " +
         list(arrival_times_s) + "}";
}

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

}  // namespace settle
