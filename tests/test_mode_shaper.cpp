#include <gtest/gtest.h>

#include <cmath>

#include "settle/error.hpp"
#include "settle/mode.hpp"
#include "settle/shaper.hpp"

using namespace settle;

TEST(Mode, DerivedQuantities) {
  const Mode m{2.0, 0.1};
  EXPECT_DOUBLE_EQ(m.omega_rad_s(), 4.0 * std::numbers::pi);
  EXPECT_DOUBLE_EQ(m.damped_omega_rad_s(), 4.0 * std::numbers::pi * std::sqrt(0.99));
  EXPECT_DOUBLE_EQ(m.damped_period_s(), 1.0 / (2.0 * std::sqrt(0.99)));
  EXPECT_EQ(m.to_string(), "Mode{2, 0.1}");
  // The paper's single-joint rig: 17.872 rad/s (its eq. 33 holds only for rad/s), not Hz.
  EXPECT_NEAR(mode_from_omega(17.872, 0.0089).frequency_hz, 2.84441, 1e-5);
}

TEST(Mode, RejectsBadValuesNamingThem) {
  for (double f : {0.0, -1.0, double(NAN), double(INFINITY)}) {
    EXPECT_THROW(Mode({f, 0.01}).validate(), InvalidArgument) << f;
  }
  for (double z : {-0.01, 1.0, 1.2, double(NAN)})
    EXPECT_THROW(Mode({1.0, z}).validate(), InvalidArgument) << z;
  try {
    Mode{1.0, 1.2}.validate("mode 0");
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "damping ratio 1.2 of mode 0 must be in [0, 1)");
  }
}

TEST(Shaper, MakeSortsMergesAndValidates) {
  const Shaper s = make_shaper("custom", {}, {{0.2, 0.25}, {0.1, 0.5}, {0.2, 0.25}}, 0.0);
  ASSERT_EQ(s.impulses.size(), 2u);
  EXPECT_DOUBLE_EQ(s.impulses[0].time_s, 0.0);  // shifted to start at 0
  EXPECT_DOUBLE_EQ(s.impulses[1].time_s, 0.1);
  EXPECT_DOUBLE_EQ(s.impulses[1].amplitude, 0.5);
  EXPECT_DOUBLE_EQ(s.duration_s(), 0.1);
  EXPECT_TRUE(s.is_positive());
  EXPECT_THROW(make_shaper("x", {}, {{0.0, 0.5}}), InvalidArgument);              // ΣA ≠ 1
  EXPECT_THROW(make_shaper("x", {}, {}), InvalidArgument);                        // empty
  EXPECT_THROW(make_shaper("x", {}, {{0.0, 0.5}, {NAN, 0.5}}), InvalidArgument);  // NaN
  Shaper off_grid{"x", {}, {{0.0, 0.5}, {0.0105, 0.5}}, 100.0};
  EXPECT_THROW(off_grid.validate(), InvalidArgument);
}

TEST(Shaper, ResidualOfUnitImpulseIsOne) {
  const Shaper unit;
  EXPECT_DOUBLE_EQ(residual_vibration(unit, Mode{3.0, 0.05}), 1.0);
}

// The residual V equals the amplitude of the actual simulated impulse response after the last
// impulse, relative to a single unit impulse (an independent path: the paper's eqs. 3–8).
TEST(Shaper, ResidualMatchesSummedImpulseResponses) {
  const Mode plant{2.5, 0.07};
  const Shaper s = make_shaper("custom", {}, {{0.0, 0.3}, {0.13, 0.45}, {0.29, 0.25}});
  const double wn = plant.omega_rad_s(), wd = plant.damped_omega_rad_s();
  auto response = [&](double t) {
    double y = 0.0;
    for (const auto& p : s.impulses) {
      if (t >= p.time_s) {
        const double tau = t - p.time_s;
        y += p.amplitude * wn / std::sqrt(1 - 0.0049) * std::exp(-plant.damping_ratio * wn * tau) *
             std::sin(wd * tau);
      }
    }
    return y;
  };
  // Envelope ratio: fit the free response after t_n by its two quadrature samples.
  const double tn = s.duration_s();
  const double t1 = tn + 1.0, t2 = t1 + 0.25 * 2 * std::numbers::pi / wd;
  const double unit_env =
      wn / std::sqrt(1 - 0.0049) * std::exp(-plant.damping_ratio * wn * (t1 - tn));
  const double a = response(t1), b = response(t2) * std::exp(plant.damping_ratio * wn * (t2 - t1));
  EXPECT_NEAR(std::hypot(a, b) / unit_env, residual_vibration(s, plant), 1e-12);
}

TEST(Shaper, ConvolveMultipliesSensitivities) {
  const Shaper a = make_shaper("a", {}, {{0.0, 0.6}, {0.1, 0.4}});
  const Shaper b = make_shaper("b", {}, {{0.0, 0.5}, {0.037, 0.5}});
  const Shaper c = convolve(a, b);
  EXPECT_EQ(c.name, "a*b");
  EXPECT_EQ(c.impulses.size(), 4u);
  for (double f : {0.5, 3.0, 7.7, 13.0}) {
    const Mode m{f, 0.03};
    EXPECT_NEAR(residual_vibration(c, m), residual_vibration(a, m) * residual_vibration(b, m),
                1e-12);
  }
}
