#include <gtest/gtest.h>

#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/robustness.hpp"

using namespace settle;

// Insensitivity widths I(5 %) at ζ = 0 (Singhose et al. 1994/1997).
TEST(Robustness, InsensitivityWidthsMatchLiterature) {
  const Mode m{4.0, 0.0};
  EXPECT_NEAR(insensitivity_band(zv(m), m, 0.05).width, 0.064, 0.003);
  EXPECT_NEAR(insensitivity_band(zvd(m), m, 0.05).width, 0.288, 0.003);
  EXPECT_NEAR(insensitivity_band(zv_family(m, 2), m, 0.05).width, 0.481, 0.003);
  EXPECT_NEAR(insensitivity_band(ei(m, 0.05), m, 0.05).width, 0.400, 0.003);
  EXPECT_NEAR(insensitivity_band(ei2(m, 0.05), m, 0.05).width, 0.725, 0.003);
  EXPECT_NEAR(insensitivity_band(ei3(m, 0.05), m, 0.05).width, 0.964, 0.003);
}

// Singhose et al. 1994/1997: at ±10 % frequency error and ζ = 0.05, ZV ≈ 14 %, ZVD ≈ 2 %, EI ≤ 3 %.
TEST(Robustness, ResidualAtTenPercentError) {
  const Mode m{6.0, 0.05};
  for (double e : {-0.1, 0.1}) {
    const Mode off{6.0 * (1 + e), 0.05};
    EXPECT_NEAR(residual_vibration(zv(m), off), 0.15, 0.02) << e;
    EXPECT_NEAR(residual_vibration(zvd(m), off), 0.02, 0.01) << e;
    EXPECT_LE(residual_vibration(ei(m, 0.05), off), 0.03) << e;
  }
}

TEST(Robustness, SensitivityCurveAndBadInput) {
  const Mode m{4.0, 0.02};
  const auto curve = sensitivity_curve(zv(m), 0.02, 2.0, 6.0, 5);
  ASSERT_EQ(curve.size(), 5u);
  EXPECT_DOUBLE_EQ(curve[2].frequency_hz, 4.0);
  EXPECT_LT(curve[2].residual, 1e-12);
  EXPECT_THROW(sensitivity_curve(zv(m), 0.02, 6.0, 2.0, 5), InvalidArgument);
  EXPECT_THROW(sensitivity_curve(zv(m), 0.02, 0.0, 2.0, 5), InvalidArgument);
  EXPECT_THROW(sensitivity_curve(zv(m), 0.02, 1.0, 2.0, 1), InvalidArgument);
  EXPECT_THROW(sensitivity_curve(zv(m), 1.5, 1.0, 2.0, 3), InvalidArgument);
  EXPECT_THROW(insensitivity_band(zv(m), m, 0.0), InvalidArgument);
  EXPECT_THROW(insensitivity_band(zv(m), m, 1.0), InvalidArgument);
}
