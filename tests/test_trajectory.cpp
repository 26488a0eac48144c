#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/trajectory.hpp"
#include "test_support.hpp"

using namespace settle;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// The minimum-jerk quintic 10s³ − 15s⁴ + 6s⁵ from a to b over [0, T]: zero velocity and
// acceleration at both ends, so with samples at 0 and T the quintic-Hermite interpolant of any
// sampling of it is the polynomial itself, and the hold outside is its exact continuation.
struct MinJerk {
  double a = 0.0, b = 1.0, T = 1.0;
  [[nodiscard]] std::array<double, 4> at(double t) const {  // p, v, a, j
    if (t <= 0.0) return {a, 0, 0, 0};
    if (t >= T) return {b, 0, 0, 0};
    const double s = t / T, d = b - a;
    return {a + d * (10 * s * s * s - 15 * s * s * s * s + 6 * s * s * s * s * s),
            d / T * (30 * s * s - 60 * s * s * s + 30 * s * s * s * s),
            d / (T * T) * (60 * s - 180 * s * s + 120 * s * s * s),
            d / (T * T * T) * (60 - 360 * s + 360 * s * s)};
  }
};

JointTrajectory min_jerk_trajectory(const std::vector<MinJerk>& joints, std::vector<double> t) {
  std::vector<std::vector<double>> p(joints.size()), v = p, a = p;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    for (double tk : t) {
      const auto x = joints[j].at(tk);
      p[j].push_back(x[0]);
      v[j].push_back(x[1]);
      a[j].push_back(x[2]);
    }
  }
  return make_trajectory(default_joint_names(joints.size()), std::move(t), p, v, a);
}

// An independent plant: the exact discretisation of ÿ + 2ζω ẏ + ω² y = ω² u with u linear
// between samples (first-order hold), from the matrix exponential of the augmented system
// ż = M z, z = (y, ẏ, u, u̇) (Van Loan 1978). Nothing here uses the library.
class Plant {
 public:
  Plant(double frequency_hz, double damping_ratio, double h)
      : w_(2 * std::numbers::pi * frequency_hz), z_(damping_ratio), h_(h) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
    m(0, 1) = 1.0;
    m(1, 0) = -w_ * w_;
    m(1, 1) = -2 * z_ * w_;
    m(1, 2) = w_ * w_;
    m(2, 3) = 1.0;
    phi_ = (m * h_).exp();
  }

  // Residual vibration amplitude of the response to the command samples u (at spacing h),
  // after u has become constant: the free-response envelope √(e² + ((ė + σe)/ω_d)²) at the
  // last sample, scaled back to time t_ref (measured from the first sample) so that two
  // responses whose motions end at different times compare like V does.
  [[nodiscard]] double residual(std::vector<double> u, double t_ref) const {
    u.insert(u.end(), 200, u.back());  // settle into free response at a constant command
    Eigen::Vector4d x(u[0], 0.0, u[0], 0.0);
    for (std::size_t k = 0; k + 1 < u.size(); ++k) {
      x(2) = u[k];
      x(3) = (u[k + 1] - u[k]) / h_;
      x = phi_ * x;
    }
    const double sigma = z_ * w_, wd = w_ * std::sqrt(1 - z_ * z_);
    const double e = x(0) - u.back(), de = x(1);
    const double t_end = h_ * static_cast<double>(u.size() - 1);
    return std::hypot(e, (de + sigma * e) / wd) * std::exp(sigma * (t_end - t_ref));
  }

 private:
  double w_, z_, h_;
  Eigen::Matrix4d phi_;
};

double max_step(const std::vector<double>& y) {
  double m = 0.0;
  for (std::size_t k = 1; k < y.size(); ++k) m = std::max(m, std::abs(y[k] - y[k - 1]));
  return m;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// JointTrajectory

// A not-a-knot cubic spline reproduces every cubic polynomial exactly (de Boor, A Practical
// Guide to Splines, ch. IV), so the derived derivatives must be the cubic's own.
TEST(Trajectory, SplineDerivativesReproduceCubicsExactly) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> c(-2.0, 2.0), gap(0.05, 1.0);
  for (std::size_t m : {4u, 5u, 9u, 60u}) {
    const double c0 = c(rng), c1 = c(rng), c2 = c(rng), c3 = c(rng);
    std::vector<double> t{c(rng)};
    while (t.size() < m) t.push_back(t.back() + gap(rng));
    std::vector<double> p;
    for (double x : t) p.push_back(c0 + x * (c1 + x * (c2 + x * c3)));
    const JointTrajectory tr = make_trajectory({"a"}, t, {p});
    for (std::size_t k = 0; k < m; ++k) {
      const double x = t[k];
      EXPECT_NEAR(tr.velocities_rad_s[0][k], c1 + x * (2 * c2 + 3 * c3 * x), 1e-9) << m;
      EXPECT_NEAR(tr.accelerations_rad_s2[0][k], 2 * c2 + 6 * c3 * x, 1e-8) << m;
    }
    // Between samples the interpolant is the cubic too.
    std::uniform_real_distribution<double> inside(t.front(), t.back());
    for (int i = 0; i < 20; ++i) {
      const double x = inside(rng);
      const JointState s = evaluate(tr, x);
      EXPECT_NEAR(s.position_rad[0], c0 + x * (c1 + x * (c2 + x * c3)), 1e-9);
      EXPECT_NEAR(s.velocity_rad_s[0], c1 + x * (2 * c2 + 3 * c3 * x), 1e-8);
      EXPECT_NEAR(s.jerk_rad_s3[0], 6 * c3, 1e-6);
    }
  }
}

TEST(Trajectory, FewSamples) {
  const JointTrajectory one = make_trajectory({"a"}, {2.0}, {{0.5}});
  EXPECT_EQ(one.velocities_rad_s[0][0], 0.0);
  EXPECT_EQ(evaluate(one, 7.0).position_rad[0], 0.5);
  const JointTrajectory two = make_trajectory({"a"}, {0.0, 2.0}, {{1.0, 2.0}});
  EXPECT_DOUBLE_EQ(evaluate(two, 0.5).position_rad[0], 1.25);
  EXPECT_DOUBLE_EQ(evaluate(two, 0.5).velocity_rad_s[0], 0.5);
  // Three points: the parabola 1 + t² through (0, 1), (1, 2), (3, 10).
  const JointTrajectory three = make_trajectory({"a"}, {0.0, 1.0, 3.0}, {{1.0, 2.0, 10.0}});
  EXPECT_NEAR(three.velocities_rad_s[0][2], 6.0, 1e-12);
  EXPECT_NEAR(evaluate(three, 2.0).position_rad[0], 5.0, 1e-12);
  EXPECT_NEAR(evaluate(three, 2.0).acceleration_rad_s2[0], 2.0, 1e-12);
}

TEST(Trajectory, HoldsAtRestOutsideAndReturnsSamplesOnThem) {
  const MinJerk mj{0.2, 1.2, 0.8};
  const JointTrajectory tr = min_jerk_trajectory({mj}, {0.0, 0.1, 0.35, 0.5, 0.8});
  EXPECT_EQ(evaluate(tr, -1.0).position_rad[0], 0.2);
  EXPECT_EQ(evaluate(tr, -1.0).velocity_rad_s[0], 0.0);
  EXPECT_EQ(evaluate(tr, 5.0).position_rad[0], 1.2);
  EXPECT_EQ(evaluate(tr, 0.35).position_rad[0], tr.positions_rad[0][2]);
  // Resampling on its own times is the identity.
  EXPECT_EQ(resample(tr, tr.time_s), tr);
  // And the interpolant of a sampled quintic is the quintic, even between samples.
  for (double t : {0.03, 0.2, 0.44, 0.61, 0.79}) {
    const auto want = mj.at(t);
    const JointState s = evaluate(tr, t);
    EXPECT_NEAR(s.position_rad[0], want[0], 1e-13);
    EXPECT_NEAR(s.velocity_rad_s[0], want[1], 1e-12);
    EXPECT_NEAR(s.acceleration_rad_s2[0], want[2], 1e-10);
    EXPECT_NEAR(s.jerk_rad_s3[0], want[3], 1e-8);
  }
}

TEST(Trajectory, ResampleToACommandRate) {
  const JointTrajectory tr = min_jerk_trajectory({{0.0, 1.0, 1.0}}, {0.0, 0.5, 1.0037});
  const JointTrajectory r = resample(tr, 100.0);
  ASSERT_EQ(r.samples(), 102u);  // 0 … 1.01 s: the first grid time at or after 1.0037
  EXPECT_DOUBLE_EQ(r.time_s[37], 0.37);
  EXPECT_EQ(r.positions_rad[0].back(), 1.0);
  EXPECT_TRUE(is_uniform(r));
  EXPECT_FALSE(is_uniform(tr));
}

// The exact suprema against dense sampling of the same interpolant: never below it, and
// no further above than the sampling can miss.
TEST(Trajectory, PeaksAreTheInterpolantsSuprema) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> u(-1.0, 1.0), gap(0.01, 0.1);
  for (int rep = 0; rep < 10; ++rep) {
    std::vector<double> t{0.0};
    while (t.size() < 30) t.push_back(t.back() + gap(rng));
    std::vector<double> p;
    for (std::size_t k = 0; k < t.size(); ++k) p.push_back(u(rng));
    const JointTrajectory tr = make_trajectory({"a"}, t, {p});
    const MotionPeaks pk = peaks(tr);
    double v = 0, a = 0, j = 0;
    for (std::size_t i = 0; i + 1 < t.size(); ++i) {
      for (int s = 0; s <= 400; ++s) {
        const JointState x = evaluate(tr, t[i] + (t[i + 1] - t[i]) * s / 400.0);
        v = std::max(v, std::abs(x.velocity_rad_s[0]));
        a = std::max(a, std::abs(x.acceleration_rad_s2[0]));
        if (s < 400) j = std::max(j, std::abs(x.jerk_rad_s3[0]));
      }
    }
    EXPECT_GE(pk.velocity_rad_s[0], v * (1 - 1e-12));
    EXPECT_LE(pk.velocity_rad_s[0], v * (1 + 1e-4));
    EXPECT_GE(pk.acceleration_rad_s2[0], a * (1 - 1e-12));
    EXPECT_LE(pk.acceleration_rad_s2[0], a * (1 + 1e-4));
    EXPECT_NEAR(pk.jerk_rad_s3[0], j, 1e-9 * j);  // piecewise constant: sampled exactly
  }
}

TEST(Trajectory, RejectsBadInput) {
  EXPECT_THROW(make_trajectory({}, {0.0}, {}), InvalidArgument);
  EXPECT_THROW(make_trajectory({""}, {0.0}, {{1.0}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a"}, {}, {{}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a"}, {0.0, 0.0}, {{1.0, 2.0}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a"}, {0.0, NAN}, {{1.0, 2.0}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a"}, {0.0, 1.0}, {{1.0, NAN}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a"}, {0.0, 1.0}, {{1.0}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a", "b"}, {0.0, 1.0}, {{1.0, 2.0}}), InvalidArgument);
  EXPECT_THROW(make_trajectory({"a"}, {0.0, 1.0}, {{1.0, 2.0}}, {{0.0, 0.0}}), InvalidArgument);
  try {
    make_trajectory({"a"}, {0.0, 0.1, 0.1}, {{1.0, 2.0, 3.0}});
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(),
                 "trajectory time 2 (0.1 s) does not come after trajectory time 1 (0.1 s): "
                 "times must increase strictly");
  }
  JointTrajectory bad;  // not built with make_trajectory: no derivatives
  bad.joint_names = {"a"};
  bad.time_s = {0.0};
  bad.positions_rad = {{0.0}};
  EXPECT_THROW(evaluate(bad, 0.0), InvalidArgument);
  EXPECT_THROW(peaks(bad), InvalidArgument);
  const JointTrajectory ok = make_trajectory({"a"}, {0.0, 1.0}, {{0.0, 1.0}});
  EXPECT_THROW(evaluate(ok, NAN), InvalidArgument);
  EXPECT_THROW(resample(ok, 0.0), InvalidArgument);
  EXPECT_THROW(resample(ok, -5.0), InvalidArgument);
  EXPECT_THROW(resample(ok, double(INFINITY)), InvalidArgument);
  EXPECT_THROW(resample(ok, std::vector<double>{0.5, 0.2}), InvalidArgument);
  EXPECT_THROW(resample(ok, std::vector<double>{}), InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Planning

JointLimits one_joint(double v, double a, double j) {
  JointLimits l;
  l.velocity_rad_s = {v};
  l.acceleration_rad_s2 = {a};
  l.jerk_rad_s3 = {j};
  return l;
}

double move_time(double distance, const JointLimits& l, Profile p) {
  PathRequest r;
  r.waypoints_rad = {{0.0}, {distance}};
  r.limits = l;
  r.profile = p;
  return plan_path(r).arrival_times_s[0];
}

// Closed-form durations of time-optimal rest-to-rest profiles (Biagiotti & Melchiorri,
// Trajectory Planning for Automatic Machines and Robots, 2008, §3.2.2 and §3.4).
TEST(Plan, ReferenceDurations) {
  // Trapezoid with cruise: T = D/v + v/a.
  EXPECT_NEAR(move_time(1.0, one_joint(1.0, 2.0, 1.0), Profile::trapezoid), 1.5, 1e-14);
  // Triangle: T = 2√(D/a).
  EXPECT_NEAR(move_time(0.25, one_joint(1.0, 1.0, 1.0), Profile::trapezoid), 1.0, 1e-14);
  // S-curve reaching all three limits: T = D/v + v/a + a/j.
  EXPECT_NEAR(move_time(2.0, one_joint(1.0, 2.0, 8.0), Profile::scurve), 2.75, 1e-14);
  // S-curve reaching a but not v: v_p² /a + v_p a/j = D, T = 2(v_p/a + a/j).
  {
    const double a = 2.0, j = 8.0, d = 2.0;
    const double vp = (-a * a / j + std::sqrt(a * a * a * a / (j * j) + 4 * a * d)) / 2;
    EXPECT_NEAR(move_time(d, one_joint(10.0, a, j), Profile::scurve), 2 * (vp / a + a / j), 1e-13);
  }
  // Jerk alone limiting: T = (32 D / j)^{1/3}.
  EXPECT_NEAR(move_time(2.0, one_joint(100.0, 100.0, 8.0), Profile::scurve), 2.0, 1e-14);
  // Distance and sign do not change the shape, only its scale.
  EXPECT_NEAR(move_time(-1.0, one_joint(1.0, 2.0, 1.0), Profile::trapezoid), 1.5, 1e-14);
}

// The planned trajectory's interpolant is the profile itself, between its samples too.
TEST(Plan, InterpolantIsTheProfile) {
  const std::vector<double> zero{0.0}, one{1.0}, two{2.0};
  // Trapezoid D = 1, v = 1, a = 2: q = t² until 0.5 s, then cruise, then the mirror image.
  const JointTrajectory tr = plan_move(zero, one, one_joint(1.0, 2.0, 1.0), Profile::trapezoid);
  EXPECT_EQ(tr.interpolation, Interpolation::cubic);
  for (double t : {0.1, 0.25, 0.4}) {
    EXPECT_NEAR(evaluate(tr, t).position_rad[0], t * t, 1e-15);
    EXPECT_NEAR(evaluate(tr, t).acceleration_rad_s2[0], 2.0, 1e-13);
    EXPECT_NEAR(evaluate(tr, 1.5 - t).position_rad[0], 1.0 - t * t, 1e-15);
  }
  EXPECT_NEAR(evaluate(tr, 0.8).position_rad[0], 0.25 + 0.3, 1e-15);
  EXPECT_NEAR(evaluate(tr, 0.8).velocity_rad_s[0], 1.0, 1e-15);
  // S-curve D = 2, v = 1, a = 2, j = 8: jerk 8 for 0.25 s (q = 8t³/6), then a = 2 for 0.25 s.
  const JointTrajectory sc = plan_move(zero, two, one_joint(1.0, 2.0, 8.0), Profile::scurve);
  EXPECT_EQ(sc.interpolation, Interpolation::quintic);
  for (double t : {0.05, 0.2}) {
    EXPECT_NEAR(evaluate(sc, t).position_rad[0], 8 * t * t * t / 6, 1e-15);
    EXPECT_NEAR(evaluate(sc, t).jerk_rad_s3[0], 8.0, 1e-9);
  }
  const double t = 0.4, q1 = 8 * 0.25 * 0.25 * 0.25 / 6, v1 = 8 * 0.25 * 0.25 / 2;
  EXPECT_NEAR(evaluate(sc, t).position_rad[0], q1 + v1 * 0.15 + 0.15 * 0.15, 1e-15);
  EXPECT_NEAR(evaluate(sc, 0.75).position_rad[0], 0.375, 1e-15);  // v·T_a/2 at full speed
  EXPECT_NEAR(evaluate(sc, 1.5).velocity_rad_s[0], 1.0, 1e-15);
  EXPECT_EQ(sc.time_s.back(), 2.75);
}

TEST(Plan, RandomMovesRespectLimitsAndStayOnTheLine) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> pos(-150.0, 150.0);
  std::bernoulli_distribution still(0.15);
  const JointLimits lim = test::six_joint_limits();
  for (int rep = 0; rep < 40; ++rep) {
    std::vector<double> from(6), to(6);
    for (std::size_t j = 0; j < 6; ++j) {
      from[j] = pos(rng) * kDeg;
      to[j] = still(rng) ? from[j] : pos(rng) * kDeg;
    }
    const Profile profile = rep % 2 ? Profile::trapezoid : Profile::scurve;
    const JointTrajectory tr = plan_move(from, to, lim, profile);
    const MotionPeaks pk = peaks(tr);
    double use = 0.0;  // how close the busiest joint comes to a limit
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_EQ(tr.positions_rad[j].front(), from[j]);
      EXPECT_EQ(tr.positions_rad[j].back(), to[j]);
      EXPECT_EQ(tr.velocities_rad_s[j].back(), 0.0);
      EXPECT_LE(pk.velocity_rad_s[j], lim.velocity_rad_s[j] * (1 + 1e-12));
      EXPECT_LE(pk.acceleration_rad_s2[j], lim.acceleration_rad_s2[j] * (1 + 1e-12));
      use = std::max({use, pk.velocity_rad_s[j] / lim.velocity_rad_s[j],
                      pk.acceleration_rad_s2[j] / lim.acceleration_rad_s2[j]});
      if (profile == Profile::scurve) {
        EXPECT_LE(pk.jerk_rad_s3[j], lim.jerk_rad_s3[j] * (1 + 1e-9));
        use = std::max(use, pk.jerk_rad_s3[j] / lim.jerk_rad_s3[j]);
      } else {
        EXPECT_LT(pk.jerk_rad_s3[j], 1e-6);  // piecewise quadratic between its samples
      }
    }
    // Time-optimal: some joint is exactly at one of its limits.
    EXPECT_NEAR(use, 1.0, 1e-9) << rep;
    // A straight line in joint space: every joint at the same fraction of its distance.
    const JointTrajectory grid = resample(tr, 250.0);
    std::size_t lead = 0;  // the joint that moves furthest gives the path parameter
    for (std::size_t j = 1; j < 6; ++j) {
      if (std::abs(to[j] - from[j]) > std::abs(to[lead] - from[lead])) lead = j;
    }
    for (std::size_t k = 0; k < grid.samples() && to[lead] != from[lead]; ++k) {
      const double s0 = (grid.positions_rad[lead][k] - from[lead]) / (to[lead] - from[lead]);
      EXPECT_GE(s0, -1e-12);
      EXPECT_LE(s0, 1 + 1e-12);
      for (std::size_t j = 0; j < 6; ++j)
        EXPECT_NEAR(grid.positions_rad[j][k], from[j] + s0 * (to[j] - from[j]), 1e-12);
    }
  }
}

TEST(Plan, PathStopsAtEveryWaypoint) {
  PathRequest r;
  r.limits = test::six_joint_limits();
  r.waypoints_rad = {
      {0, 0, 0, 0, 0, 0}, {0.3, -0.2, 0.5, 0, 0, 0.1}, {0.1, 0.1, 0.1, 0.1, 0.1, 0.1}};
  r.dwell_s = 0.3;
  r.start_time_s = 2.0;
  for (Profile profile : {Profile::scurve, Profile::trapezoid}) {
    r.profile = profile;
    const PlannedPath p = plan_path(r);
    ASSERT_EQ(p.arrival_times_s.size(), 2u);
    EXPECT_EQ(p.departure_times_s[0], 2.0);
    EXPECT_NEAR(p.departure_times_s[1] - p.arrival_times_s[0], 0.3, 1e-12);
    const JointTrajectory grid = resample(p.trajectory, 1000.0);
    for (std::size_t k = 0; k < grid.samples(); ++k) {
      const double t = grid.time_s[k];
      if (t >= p.arrival_times_s[0] && t <= p.departure_times_s[1]) {
        for (std::size_t j = 0; j < 6; ++j) {
          EXPECT_EQ(grid.positions_rad[j][k], r.waypoints_rad[1][j]);
          EXPECT_EQ(grid.velocities_rad_s[j][k], 0.0);
        }
      }
    }
    EXPECT_EQ(p.trajectory.time_s.back(), p.arrival_times_s[1]);
    EXPECT_EQ(p.trajectory.positions_rad[3].back(), 0.1);
    EXPECT_EQ(p.trajectory.joint_names, default_joint_names(6));
  }
  // Without a dwell the path passes the middle waypoint at rest, in one sample.
  r.dwell_s = 0.0;
  const PlannedPath p = plan_path(r);
  EXPECT_EQ(p.departure_times_s[1], p.arrival_times_s[0]);
  EXPECT_EQ(evaluate(p.trajectory, p.arrival_times_s[0]).velocity_rad_s[2], 0.0);
  // Per-waypoint dwells: pass the first intermediate waypoint, rest 0.4 s at the second.
  {
    PathRequest d = r;
    d.waypoints_rad.push_back({0, 0, 0, 0, 0, 0});
    d.dwell_s = 5.0;  // overridden
    d.dwells_s = {0.0, 0.4};
    const PlannedPath q = plan_path(d);
    ASSERT_EQ(q.departure_times_s.size(), 3u);
    EXPECT_EQ(q.departure_times_s[1], q.arrival_times_s[0]);
    EXPECT_NEAR(q.departure_times_s[2] - q.arrival_times_s[1], 0.4, 1e-12);
    EXPECT_EQ(evaluate(q.trajectory, q.arrival_times_s[0]).velocity_rad_s[2], 0.0);
    EXPECT_EQ(evaluate(q.trajectory, q.arrival_times_s[1] + 0.2).position_rad[2], 0.1);
    d.dwells_s = {0.1};
    EXPECT_THROW(plan_path(d), InvalidArgument);
    d.dwells_s = {0.1, -0.1};
    EXPECT_THROW(plan_path(d), InvalidArgument);
  }
  // A move between equal waypoints takes no time.
  r.waypoints_rad = {{0.1}, {0.1}};
  r.limits = one_joint(1, 1, 1);
  const PlannedPath still = plan_path(r);
  EXPECT_EQ(still.trajectory.samples(), 1u);
  EXPECT_EQ(still.arrival_times_s[0], 2.0);
}

TEST(Plan, RejectsBadInput) {
  auto request = [] {
    PathRequest r;
    r.waypoints_rad = {{0, 0, 0, 0, 0, 0}, {0.1, 0.1, 0.1, 0.1, 0.1, 0.1}};
    r.limits = test::six_joint_limits();
    return r;
  };
  EXPECT_NO_THROW(plan_path(request()));
  PathRequest r = request();
  r.waypoints_rad.pop_back();
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.waypoints_rad[1].pop_back();
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.waypoints_rad[1][2] = NAN;
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.waypoints_rad[1][2] = 170 * kDeg;  // J3 is limited to ±160°
  try {
    plan_path(r);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "joint 3 of waypoint 1 is 170°; its limits are [-160, 160]°");
  }
  r = request();
  r.dwell_s = -1;
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.limits.velocity_rad_s[4] = 0;
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.limits.acceleration_rad_s2.pop_back();
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.limits.jerk_rad_s3.clear();
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r.profile = Profile::trapezoid;  // needs no jerk limits
  EXPECT_NO_THROW(plan_path(r));
  r = request();
  r.limits.position_max_rad.clear();
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.joint_names = {"a"};
  EXPECT_THROW(plan_path(r), InvalidArgument);
  r = request();
  r.start_time_s = NAN;
  EXPECT_THROW(plan_path(r), InvalidArgument);
  EXPECT_THROW(parse_profile("bang"), InvalidArgument);
  EXPECT_THROW(
      plan_move(std::vector<double>(6, 0.0), std::vector<double>(5, 0.0), test::six_joint_limits()),
      InvalidArgument);
  EXPECT_EQ(parse_profile(to_string(Profile::trapezoid)), Profile::trapezoid);
}

TEST(Trajectory, ToStringReproducesTheValue) {
  const JointTrajectory t = make_trajectory({"a"}, {0.0, 0.5}, {{0.0, 1.0}}, {{0.0, 0.0}},
                                            {{1.0, -1.0}}, Interpolation::cubic);
  EXPECT_EQ(t.to_string(),
            "make_trajectory({\"a\"}, {0, 0.5}, {{0, 1}}, {{0, 0}}, {{1, -1}}, "
            "Interpolation::cubic)");
  ShapeOptions o;
  o.sample_rate_hz = 125.0;
  o.centre_delay = true;
  EXPECT_EQ(o.to_string(), "ShapeOptions{125, true}");
  EXPECT_EQ(one_joint(1, 2, 3).to_string(), "JointLimits{{1}, {2}, {3}, {}, {}}");
  EXPECT_EQ(evaluate(t, 1.0).to_string(), "JointState{{1}, {0}, {0}, {0}}");
  EXPECT_EQ((SegmentShaper{0.25, Shaper{}}).to_string(),
            "SegmentShaper{0.25, " + Shaper{}.to_string() + "}");
  PathRequest r;
  r.waypoints_rad = {{0.0}, {1.0}};
  r.limits = one_joint(1, 2, 3);
  EXPECT_EQ(r.to_string(),
            "PathRequest{{{0}, {1}}, JointLimits{{1}, {2}, {3}, {}, {}}, Profile::scurve, 0, {}, "
            "0, {}}");
  const PlannedPath p = plan_path(r);
  EXPECT_EQ(p.to_string().rfind("PlannedPath{make_trajectory(", 0), 0u);
  EXPECT_NE(shape(t, zv(Mode{2.0, 0.0})).to_string().find("MotionPeaks{"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Offline shaping

// Shaping evaluates the trajectory exactly at t − t_i, for any output rate and any delays: on
// a min-jerk move (whose interpolant is exact) it must equal Σ A_i q(t − t_i) computed from
// the polynomial itself, with velocities and accelerations likewise.
TEST(Shape, EvaluatesExactlyAtShiftedTimes) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> f(2.0, 15.0), z(0.0, 0.1), gap(0.001, 0.05);
  std::uniform_real_distribution<double> rate(20.0, 2000.0);
  for (int rep = 0; rep < 12; ++rep) {
    const std::vector<MinJerk> moves{{0.1, 1.3, 0.7}, {-0.4, -1.0, 0.7}};
    std::vector<double> t{0.0};
    while (t.back() < 0.7 - 0.05) t.push_back(t.back() + gap(rng));
    t.push_back(0.7);
    const JointTrajectory tr = min_jerk_trajectory(moves, t);
    const Mode m{f(rng), z(rng)};
    const Shaper s = rep % 2 ? zvd(m) : ei(m, 0.05);
    ShapeOptions o;
    o.sample_rate_hz = rep % 3 ? rate(rng) : 0.0;
    o.centre_delay = rep % 4 == 1;
    const ShapeResult r = shape(tr, s, o);
    double offset = 0.0;
    if (o.centre_delay) {
      for (const Impulse& p : s.impulses) offset += p.amplitude * p.time_s;
    }
    for (std::size_t k = 0; k < r.trajectory.samples(); ++k) {
      const double tk = r.trajectory.time_s[k];
      for (std::size_t j = 0; j < 2; ++j) {
        double p = 0, v = 0, a = 0;
        for (const Impulse& imp : s.impulses) {
          const auto x = moves[j].at(tk - imp.time_s + offset);
          p += imp.amplitude * x[0];
          v += imp.amplitude * x[1];
          a += imp.amplitude * x[2];
        }
        EXPECT_NEAR(r.trajectory.positions_rad[j][k], p, 1e-12);
        EXPECT_NEAR(r.trajectory.velocities_rad_s[j][k], v, 1e-11);
        // Accelerations of the Hermite form carry ε|p|/h² of rounding (1e-8 at h = 1 ms).
        EXPECT_NEAR(r.trajectory.accelerations_rad_s2[j][k], a, 1e-7);
      }
    }
    EXPECT_EQ(r.trajectory.positions_rad[0].back(), 1.3);
    EXPECT_EQ(r.trajectory.positions_rad[1].back(), -1.0);
    EXPECT_EQ(r.trajectory.positions_rad[0].front(), 0.1);
    EXPECT_LE(r.trajectory.time_s.front(), -offset + 1e-12);
    EXPECT_GE(r.trajectory.time_s.back(), 0.7 + s.duration_s() - offset);
  }
}

TEST(Shape, OutputTimes) {
  const JointTrajectory tr = resample(min_jerk_trajectory({{0.0, 1.0, 0.5}}, {0.0, 0.5}), 100.0);
  const Shaper s = zv(Mode{4.0, 0.0});  // 0.125 s
  // Rate 0: the input's times, then continued at the last spacing past 0.5 + 0.125 s.
  const ShapeResult r0 = shape(tr, s);
  ASSERT_EQ(r0.trajectory.samples(), tr.samples() + 13);
  EXPECT_TRUE(std::equal(tr.time_s.begin(), tr.time_s.end(), r0.trajectory.time_s.begin()));
  EXPECT_GE(r0.trajectory.time_s.back(), 0.625);
  // A rate: t_0 + k / rate up to the first time at or after the end.
  ShapeOptions o;
  o.sample_rate_hz = 8.0;
  const ShapeResult r8 = shape(tr, s, o);
  EXPECT_EQ(r8.trajectory.time_s, (std::vector<double>{0, 0.125, 0.25, 0.375, 0.5, 0.625}));
  // Centred: starts earlier by the centroid (0.0625 s), at the first spacing.
  o = {};
  o.centre_delay = true;
  const ShapeResult rc = shape(tr, s, o);
  EXPECT_NEAR(rc.trajectory.time_s.front(), -0.07, 1e-12);
  EXPECT_EQ(rc.trajectory.joint_names, tr.joint_names);
}

TEST(Shape, PositiveShapersStayWithinTheUnshapedPeaks) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> pos(-90.0, 90.0), f(3.0, 14.0), z(0.0, 0.15);
  for (int rep = 0; rep < 16; ++rep) {
    std::vector<double> from(6), to(6);
    for (std::size_t j = 0; j < 6; ++j) {
      from[j] = pos(rng) * kDeg;
      to[j] = pos(rng) * kDeg;
    }
    const Profile profile = rep % 2 ? Profile::trapezoid : Profile::scurve;
    const JointTrajectory tr = plan_move(from, to, test::six_joint_limits(), profile);
    DesignRequest d;
    d.kind = std::array{ShaperKind::zv, ShaperKind::zvd, ShaperKind::mzv, ShaperKind::ei,
                        ShaperKind::ei2}[static_cast<std::size_t>(rep) % 5];
    d.modes = {{f(rng), z(rng)}};
    d.sample_rate_hz = rep % 3 ? 0.0 : 500.0;
    const Shaper s = design(d);
    ASSERT_TRUE(s.is_positive());
    ShapeOptions o;
    o.sample_rate_hz = rep % 4 ? 500.0 : 0.0;
    const ShapeResult r = shape(tr, s, o);
    EXPECT_TRUE(r.within_unshaped_peaks) << r.unshaped.to_string() << r.shaped.to_string();
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_LE(r.shaped.velocity_rad_s[j], r.unshaped.velocity_rad_s[j] * (1 + 1e-12) + 1e-15);
      EXPECT_LE(r.shaped.acceleration_rad_s2[j],
                r.unshaped.acceleration_rad_s2[j] * (1 + 1e-12) + 1e-15);
      EXPECT_LE(r.shaped.jerk_rad_s3[j], r.unshaped.jerk_rad_s3[j] * (1 + 1e-12) + 1e-15);
      EXPECT_EQ(r.trajectory.positions_rad[j].back(), to[j]);
      EXPECT_EQ(r.trajectory.positions_rad[j].front(), from[j]);
    }
  }
}

// A unity-magnitude shaper (amplitudes 1, −1, 1) is not a convex combination: on a short
// triangular move (acceleration +a for 0.1 s, then −a) whose phases overlap its 0.06 s copies,
// the acceleration reaches −2a, and the result must say so.
TEST(Shape, NegativeShapersAreFlagged) {
  const JointTrajectory tr = plan_move(std::vector<double>{0.0}, std::vector<double>{0.04},
                                       one_joint(1.0, 4.0, 40.0), Profile::trapezoid);
  const Shaper um = make_shaper("custom", {}, {{0.0, 1.0}, {0.06, -1.0}, {0.12, 1.0}});
  ShapeOptions o;
  o.sample_rate_hz = 1000.0;
  const ShapeResult r = shape(tr, um, o);
  EXPECT_FALSE(r.within_unshaped_peaks);
  EXPECT_GT(r.shaped.acceleration_rad_s2[0], r.unshaped.acceleration_rad_s2[0] * 1.5);
  EXPECT_EQ(r.trajectory.positions_rad[0].back(), 0.04);
}

// The area between the unshaped and the shaped move is Δq Σ A_i t_i (each delayed copy lags by
// t_i); centring removes it.
TEST(Shape, CentringRemovesTheMeanLag) {
  const JointTrajectory tr = plan_move(std::vector<double>{0.2}, std::vector<double>{1.0},
                                       one_joint(1.0, 4.0, 40.0), Profile::scurve);
  const Shaper s = zvd(Mode{3.0, 0.05});
  double centroid = 0.0;
  for (const Impulse& p : s.impulses) centroid += p.amplitude * p.time_s;
  for (bool centre : {false, true}) {
    ShapeOptions o;
    o.centre_delay = centre;
    o.sample_rate_hz = 1000.0;
    const ShapeResult r = shape(tr, s, o);
    double area = 0.0;  // ∫ (q − y) dt, trapezoid rule on the output grid
    const auto& t = r.trajectory.time_s;
    const JointTrajectory q = resample(tr, t);
    for (std::size_t k = 0; k + 1 < t.size(); ++k) {
      auto gap = [&](std::size_t i) {
        return q.positions_rad[0][i] - r.trajectory.positions_rad[0][i];
      };
      area += 0.5 * (gap(k) + gap(k + 1)) * (t[k + 1] - t[k]);
    }
    EXPECT_NEAR(area, centre ? 0.0 : 0.8 * centroid, 1e-6) << centre;
  }
}

TEST(Shape, RejectsBadInput) {
  const JointTrajectory tr = make_trajectory({"a"}, {0.0, 1.0}, {{0.0, 1.0}});
  Shaper s = zv(Mode{2.0, 0.0});
  ShapeOptions o;
  o.sample_rate_hz = -1.0;
  EXPECT_THROW(shape(tr, s, o), InvalidArgument);
  o.sample_rate_hz = NAN;
  EXPECT_THROW(shape(tr, s, o), InvalidArgument);
  o.sample_rate_hz = 1e12;  // 1e12 samples
  EXPECT_THROW(shape(tr, s, o), InvalidArgument);
  Shaper bad = s;
  bad.impulses[1].amplitude = 0.7;  // ΣA ≠ 1
  EXPECT_THROW(shape(tr, bad), InvalidArgument);
  JointTrajectory broken = tr;
  broken.time_s[1] = 0.0;
  EXPECT_THROW(shape(broken, s), InvalidArgument);
  EXPECT_THROW(shape(tr, std::vector<SegmentShaper>{}), InvalidArgument);
  EXPECT_THROW(shape(tr, std::vector<SegmentShaper>{{0.5, s}, {0.5, s}}), InvalidArgument);
  EXPECT_THROW(shape(tr, std::vector<SegmentShaper>{{0.0, s}, {NAN, s}}), InvalidArgument);
  EXPECT_THROW(shape(tr, std::vector<SegmentShaper>{{0.0, s}, {0.5, bad}}), InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Acceptance: a shaped move through an independent plant.

// At the design mode the residual must drop below 1 % of the unshaped one, both for the
// grid-exact design at the command rate and for the continuous design evaluated exactly at the
// shifted times; off the design mode the ratio is the shaper's V (exactly, for the grid design:
// integer delays commute with the plant's linear interpolation). The figures are recorded as
// test properties (--gtest_output=xml) for docs/trajectories.md.
TEST(ShapePlant, ResidualAtAndOffTheDesignMode) {
  double worst_grid_error = 0.0;
  const Mode design_mode{8.0, 0.02};
  std::vector<double> from{0, 10 * kDeg, 0, 0, 0, 0}, to{20 * kDeg, 40 * kDeg, -30 * kDeg, 0, 0, 0};
  for (double rate : {1000.0, 125.0}) {
    for (ShaperKind kind : {ShaperKind::zv, ShaperKind::zvd}) {
      for (Profile profile : {Profile::trapezoid, Profile::scurve}) {
        const std::string what = std::to_string(rate) + " Hz " + std::string(to_string(kind)) +
                                 " " + std::string(to_string(profile));
        PathRequest req;
        req.waypoints_rad = {from, to};
        req.limits = test::six_joint_limits();
        req.profile = profile;
        const PlannedPath path = plan_path(req);
        const JointTrajectory unshaped = resample(path.trajectory, rate);
        const double h = 1.0 / rate, arrival = path.arrival_times_s[0];
        for (double grid_rate : {rate, 0.0}) {
          DesignRequest d;
          d.kind = kind;
          d.modes = {design_mode};
          d.sample_rate_hz = grid_rate;
          const Shaper s = design(d);
          ShapeOptions o;
          o.sample_rate_hz = rate;
          const ShapeResult shaped = shape(path.trajectory, s, o);
          for (double error : {0.0, -0.2, -0.1, 0.1, 0.2}) {
            const Mode plant_mode{design_mode.frequency_hz * (1 + error),
                                  design_mode.damping_ratio};
            const Plant plant(plant_mode.frequency_hz, plant_mode.damping_ratio, h);
            for (std::size_t j : {0u, 1u}) {
              const double before = plant.residual(unshaped.positions_rad[j], arrival);
              const double after =
                  plant.residual(shaped.trajectory.positions_rad[j], arrival + s.duration_s());
              ASSERT_GT(before, 1e-4) << what;  // the unshaped move does ring
              const double ratio = after / before, v = residual_vibration(s, plant_mode);
              if (error == 0.0) {
                EXPECT_LT(ratio, 0.01) << what << " grid " << grid_rate;
                if (j == 0) {
                  char key[96];
                  std::snprintf(key, sizeof key, "ratio_%gHz_%s_%s_%s", rate,
                                std::string(to_string(kind)).c_str(),
                                std::string(to_string(profile)).c_str(),
                                grid_rate > 0 ? "grid" : "continuous");
                  char value[32];
                  std::snprintf(value, sizeof value, "%.2e", ratio);
                  RecordProperty(key, value);
                }
              }
              if (grid_rate > 0) {
                EXPECT_NEAR(ratio, v, 1e-6) << what << " error " << error;
                worst_grid_error = std::max(worst_grid_error, std::abs(ratio - v));
              } else {
                // Continuous design: the samples are exact, only the plant's linear
                // interpolation between them differs from the continuous shaped motion.
                EXPECT_LE(ratio, v + 0.01) << what << " error " << error;
              }
            }
          }
        }
      }
    }
  }
  char value[32];
  std::snprintf(value, sizeof value, "%.2e", worst_grid_error);
  RecordProperty("worst_grid_ratio_minus_V", value);
}

// ---------------------------------------------------------------------------------------------
// Per-segment shapers

// Switching shapers at every arrival of a multi-stop path. When each stop lasts at least as
// long as the shaper of the move that ends there, the shaped moves do not overlap and the
// superposed command never steps further between samples than the unshaped one; without a
// stop they may overlap (their steps add, which can exceed the unshaped step when shapers are
// longer than the braking), but nothing jumps. It always ends exactly. The usual gather form,
// switched at the same instants, jumps.
TEST(ShapeSegments, SwitchingNeverJumpsAndEndsExactly) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> pos(-60.0, 60.0), f(4.0, 12.0), z(0.0, 0.1),
      extra(0.0, 0.2);
  double worst_gather = 0.0;
  for (int rep = 0; rep < 24; ++rep) {
    const double rate = rep % 2 ? 1000.0 : 125.0;
    const bool overlap = rep < 8;
    const std::size_t stops = 3 + static_cast<std::size_t>(rep % 3);
    std::vector<Shaper> shapers;
    PathRequest req;
    req.limits = test::six_joint_limits();
    for (std::size_t w = 0; w < stops; ++w) {
      std::vector<double> q(6);
      for (double& x : q) x = pos(rng) * kDeg;
      req.waypoints_rad.push_back(q);
      if (w + 1 == stops) break;
      DesignRequest d;
      d.kind = w % 2 ? ShaperKind::zvd : ShaperKind::zv;
      d.modes = {{f(rng), z(rng)}};
      d.sample_rate_hz = rate;
      shapers.push_back(design(d));
      if (!overlap) req.dwell_s = std::max(req.dwell_s, shapers.back().duration_s());
    }
    if (!overlap) req.dwell_s += extra(rng);
    req.profile = rep % 3 ? Profile::scurve : Profile::trapezoid;
    const PlannedPath path = plan_path(req);
    std::vector<SegmentShaper> segs;
    for (std::size_t m = 0; m + 1 < stops; ++m) {
      // Switch at the previous arrival (the earliest instant the next move's increment can
      // begin), while the previous shaped move is still ringing out.
      segs.push_back(
          {m == 0 ? path.departure_times_s[0] : path.arrival_times_s[m - 1], shapers[m]});
    }
    ShapeOptions o;
    o.sample_rate_hz = rate;
    const ShapeResult r = shape(path.trajectory, segs, o);
    const JointTrajectory unshaped = resample(path.trajectory, r.trajectory.time_s);
    // The input at every segment's shifted times, for the gather form below.
    std::vector<std::vector<JointTrajectory>> delayed(segs.size());
    for (std::size_t s = 0; s < segs.size(); ++s) {
      for (const Impulse& p : segs[s].shaper.impulses) {
        std::vector<double> t = r.trajectory.time_s;
        for (double& x : t) x -= p.time_s;
        delayed[s].push_back(resample(path.trajectory, t));
      }
    }
    for (std::size_t j = 0; j < 6; ++j) {
      const double step_unshaped = max_step(unshaped.positions_rad[j]);
      const double step_shaped = max_step(r.trajectory.positions_rad[j]);
      if (overlap) {
        EXPECT_LE(step_shaped, 2 * step_unshaped) << "rep " << rep << " joint " << j;
      } else {
        EXPECT_LE(step_shaped, step_unshaped * (1 + 1e-12)) << "rep " << rep << " joint " << j;
      }
      EXPECT_EQ(r.trajectory.positions_rad[j].back(), req.waypoints_rad.back()[j]);
      // The gather form y(t) = Σ A_i q(t − t_i) with the shaper of the segment t falls in.
      std::vector<double> gather;
      for (std::size_t k = 0; k < r.trajectory.samples(); ++k) {
        std::size_t s = 0;
        while (s + 1 < segs.size() && r.trajectory.time_s[k] >= segs[s + 1].start_time_s) ++s;
        double y = 0.0;
        for (std::size_t i = 0; i < segs[s].shaper.impulses.size(); ++i)
          y += segs[s].shaper.impulses[i].amplitude * delayed[s][i].positions_rad[j][k];
        gather.push_back(y);
      }
      worst_gather = std::max(worst_gather, max_step(gather) / step_unshaped);
    }
  }
  EXPECT_GT(worst_gather, 3.0) << "the gather form should jump at a switch";
  RecordProperty("worst_gather_step_ratio", std::to_string(worst_gather));
}
