// tune(): worst-case residuals over a band and the recommendation (tune.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/tune.hpp"

namespace settle {
namespace {

TEST(WorstResidual, ZvMatchesItsClosedForm) {
  // Undamped ZV: V(f) = |cos(π f / (2 f_n))| (Singer & Seering 1990), largest at the band's
  // edge farthest from f_n in ratio: at 0.9 f_n, |cos(0.45 π)| = sin(0.05 π).
  const Shaper s = zv(Mode{10.0, 0.0});
  const WorstResidual w = worst_residual(s, Range{9.0, 11.0}, Range{0.0, 0.0});
  EXPECT_NEAR(w.residual, std::sin(0.05 * std::numbers::pi), 1e-12);
  EXPECT_TRUE(w.frequency_hz == 9.0 || w.frequency_hz == 11.0);
}

TEST(WorstResidual, FindsAnInteriorHumpBetweenGridPoints) {
  // EI's hump is at f_n, with V = vtol: a coarse scan that misses f_n is refined onto it.
  const Shaper s = ei(Mode{7.0, 0.0}, 0.05);
  const WorstResidual w = worst_residual(s, Range{6.9, 7.13}, Range{0.0, 0.0}, 1, 4);
  EXPECT_NEAR(w.residual, 0.05, 1e-6);
  EXPECT_NEAR(w.frequency_hz, 7.0, 1e-3);
}

TEST(Tune, RecommendsTheShortestDesignWithinTheTolerance) {
  const Mode mode{8.0, 0.01};
  TuneOptions o;
  o.sample_rate_hz = 250.0;
  const TuneResult t = tune(mode, 0.02, 0.002, o);
  EXPECT_DOUBLE_EQ(t.band_hz.low, 7.2);  // ±10 % is wider than ±2σ = ±0.04 Hz
  EXPECT_DOUBLE_EQ(t.band_hz.high, 8.8);
  EXPECT_NEAR(t.damping.low, 0.006, 1e-12);
  ASSERT_FALSE(t.candidates.empty());
  for (std::size_t i = 0; i < t.recommended; ++i) EXPECT_FALSE(t.candidates[i].meets_vtol);
  const TuneCandidate& r = t.candidates[t.recommended];
  EXPECT_TRUE(r.meets_vtol);
  EXPECT_TRUE(r.pareto);
  EXPECT_EQ(t.reason.rfind(r.shaper.name + " (delay", 0), 0u) << t.reason;
  for (const TuneCandidate& c : t.candidates) EXPECT_DOUBLE_EQ(c.shaper.sample_rate_hz, 250.0);
}

TEST(Tune, WithoutADesignThatMeetsItRecommendsTheLeastResidual) {
  TuneOptions o;
  o.vtol = 1e-4;
  o.margin = 0.3;
  o.shapers = {ShaperKind::zv, ShaperKind::zvd};
  const TuneResult t = tune(Mode{5.0, 0.0}, 0.0, 0.0, o);
  EXPECT_EQ(t.candidates[t.recommended].shaper.name, "zvd");
  EXPECT_EQ(t.reason.rfind("no design keeps", 0), 0u) << t.reason;
}

TEST(Tune, BadInputNamesTheValue) {
  TuneOptions o;
  o.margin = 0.95;
  EXPECT_THROW((void)tune(Mode{5.0, 0.0}, 0.0, 0.0, o), InvalidArgument);
  o = {};
  o.sample_rate_hz = 10.0;
  try {
    (void)tune(Mode{5.0, 0.0}, 0.0, 0.0, o);
    FAIL() << "a band at the Nyquist frequency was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("Nyquist"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)tune(Mode{5.0, 1.2}, 0.0, 0.0), InvalidArgument);
  EXPECT_THROW((void)tune(Mode{5.0, 0.0}, -1.0, 0.0), InvalidArgument);
  o = {};
  o.shapers = {ShaperKind::zv, ShaperKind::zv};
  EXPECT_THROW((void)tune(Mode{5.0, 0.0}, 0.0, 0.0, o), InvalidArgument);
}

}  // namespace
}  // namespace settle
