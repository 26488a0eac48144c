#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "../src/design_ei_detail.hpp"  // the EI family's warm start is checked directly
#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/robustness.hpp"
#include "test_support.hpp"

using namespace settle;

namespace {

// Heights of the humps of V(f): the local maxima inside the contiguous region around f_n
// where V ≤ limit, each refined by golden section. For an exact design a limit just above
// vtol holds exactly its humps (a hump that overshoots cuts the region and changes the
// count); heavy damping can leave an outer lobe below 1.5 vtol, so the limit must be tight.
std::vector<double> hump_heights(const Shaper& s, const Mode& m, double limit) {
  auto v = [&](double r) {
    return residual_vibration(s, Mode{r * m.frequency_hz, m.damping_ratio});
  };
  const double step = 5e-4;
  auto region_edge = [&](double dir) {
    double r = 1.0;
    while (r + dir * step > 0.05 && r + dir * step < 4.0 && v(r + dir * step) <= limit)
      r += dir * step;
    return r;
  };
  const double lo = region_edge(-1.0), hi = region_edge(1.0);
  std::vector<double> humps;
  for (double r = lo + step; r < hi - step; r += step) {
    if (v(r) >= v(r - step) && v(r) > v(r + step)) {
      double a = r - step, b = r + step;
      const double g = (std::sqrt(5.0) - 1) / 2;
      for (int k = 0; k < 60; ++k) {
        const double c = b - g * (b - a), d = a + g * (b - a);
        if (v(c) > v(d))
          b = d;
        else
          a = c;
      }
      humps.push_back(v(0.5 * (a + b)));
    }
  }
  return humps;
}

}  // namespace

// The paper's eq. 33 single-joint shapers; ω_n = 17.872 rad/s (not Hz: the paper's eq. 33 holds
// only for rad/s), ζ = 0.0089.
TEST(Design, PaperSingleJointShapers) {
  const Mode rig = mode_from_omega(17.872, 0.0089);
  const Shaper s_zv = zv(rig);
  ASSERT_EQ(s_zv.impulses.size(), 2u);
  EXPECT_NEAR(s_zv.impulses[0].amplitude, 0.5070, 1e-4);
  EXPECT_NEAR(s_zv.impulses[1].amplitude, 0.4930, 1e-4);
  EXPECT_NEAR(s_zv.impulses[1].time_s, 0.1758, 5e-5);
  const Shaper s_zvd = zvd(rig);
  ASSERT_EQ(s_zvd.impulses.size(), 3u);
  // The paper prints 0.2570/0.4999/0.2431 (exact: 0.257039/0.499902/0.243059).
  EXPECT_NEAR(s_zvd.impulses[0].amplitude, 0.2570, 1e-4);
  EXPECT_NEAR(s_zvd.impulses[1].amplitude, 0.4999, 1e-4);
  EXPECT_NEAR(s_zvd.impulses[2].amplitude, 0.2431, 1e-4);
  EXPECT_NEAR(s_zvd.impulses[1].time_s, 0.1758, 5e-5);
  EXPECT_NEAR(s_zvd.impulses[2].time_s, 0.3516, 5e-5);
}

TEST(Design, ZvFamilyIsExactAtRandomModes) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> f(0.2, 80.0), z(0.0, 0.6);
  for (int i = 0; i < 200; ++i) {
    const Mode m{f(rng), z(rng)};
    for (int order = 0; order <= 4; ++order) {
      const Shaper s = zv_family(m, order);
      EXPECT_LT(residual_vibration(s, m), 1e-12) << m.to_string() << " order " << order;
      EXPECT_NEAR(s.duration_s(), 0.5 * (order + 1) * m.damped_period_s(), 1e-12);
      EXPECT_TRUE(s.is_positive());
    }
    EXPECT_LT(residual_vibration(mzv(m), m), 1e-12) << m.to_string();
    EXPECT_NEAR(mzv(m).duration_s(), 0.75 * m.damped_period_s(), 1e-12);
  }
}

// A derivative constraint makes the zero at f_n a double zero: V grows like h² instead of h.
TEST(Design, ZvdHasZeroSlopeAtTheMode) {
  const Mode m{7.3, 0.04};
  auto v = [&](const Shaper& s, double h) {
    return residual_vibration(s, Mode{m.frequency_hz * (1 + h), m.damping_ratio});
  };
  const Shaper s = zvd(m);
  for (double h : {1e-3, -1e-3}) {
    EXPECT_LT(v(s, h), 1e-5);
    EXPECT_NEAR(v(s, 2 * h) / v(s, h), 4.0, 0.05);  // quadratic
  }
  // Central difference of V at f_n vanishes to O(h).
  EXPECT_LT(std::abs(v(s, 1e-5) - v(s, -1e-5)) / (2e-5), 1e-4);
  // ZV for contrast: linear growth, slope π/2 per unit relative error (undamped).
  EXPECT_NEAR(v(zv(m), 1e-3) / v(zv(m), 2e-3), 0.5, 0.01);
}

TEST(Design, EiFamilyHumpsEqualTolerance) {
  for (int humps = 1; humps <= 3; ++humps) {
    for (double zeta : {0.0, 0.01, 0.05, 0.1, 0.2, 0.3}) {
      for (double vtol : {0.02, 0.05, 0.1}) {
        // ei3's outermost zero runs off to high frequency near ζ = 0.27 (V = 5 %) and 0.21
        // (V = 10 %); there the exact family ends and ei3 reports NoResult (si covers it).
        if (humps == 3 && zeta > 0.2 && vtol != 0.05) continue;
        const Mode m{5.0, zeta};
        const Shaper s = ei_family(m, humps, vtol);
        const auto h = hump_heights(s, m, vtol * 1.001);
        // Exactly `humps` maxima touch vtol; heavy damping can add an outer lobe, but only below.
        const auto touching =
            std::count_if(h.begin(), h.end(), [&](double x) { return std::abs(x - vtol) < 1e-4; });
        EXPECT_EQ(touching, humps) << "humps " << humps << " zeta " << zeta << " vtol " << vtol;
        for (double height : h) {
          EXPECT_LE(height, vtol + 1e-4) << "humps " << humps << " zeta " << zeta;
          if (std::abs(height - vtol) >= 1e-4) {
            EXPECT_GE(zeta, 0.1) << "extra lobe at low damping";
          }
        }
        EXPECT_TRUE(s.is_positive());
        if (humps % 2 == 1) {
          EXPECT_NEAR(residual_vibration(s, m), vtol, 1e-10);
        } else {
          EXPECT_LT(residual_vibration(s, m), 1e-10);
        }
      }
    }
  }
}

// The published curve fit (Singhose 1997) overshoots as damping grows; the exact solve does
// not (Singhose et al. 1994/1997: hump 5.07 % at ζ = 0.1, V = 5 %).
TEST(Design, PublishedEiFitOvershootsWhereExactDoesNot) {
  const Mode m{5.0, 0.1};
  const auto fit = hump_heights(ei_curve_fit(m, 0.05), m, 0.075);
  ASSERT_EQ(fit.size(), 1u);
  EXPECT_GT(std::abs(fit[0] - 0.05), 5e-4);
  const auto exact = hump_heights(ei(m, 0.05), m, 0.075);
  ASSERT_EQ(exact.size(), 1u);
  EXPECT_NEAR(exact[0], 0.05, 1e-6);
}

// The fitted warm start (src/design_ei_seed.inc, bench/ei_seed_fit.cpp) only changes where
// Newton starts: over its whole domain — corners, edges and random points — it reaches the
// solution that the published start reaches, in at most 3 Newton steps (2 when the table is
// current; a stale table after a change of the constraints shows here first).
TEST(Design, EiWarmStartReachesThePublishedSolution) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int humps = 1; humps <= 3; ++humps) {
    const detail::EiWarmStartDomain d = detail::ei_warm_start_domain(humps);
    std::vector<std::pair<double, double>> points;  // (ζ, V)
    for (double a : {0.0, 0.5, 1.0}) {
      for (double b : {0.0, 0.5, 1.0}) {
        points.emplace_back(a * d.zeta_max, d.vtol_low + b * (d.vtol_high - d.vtol_low));
      }
    }
    for (int i = 0; i < 40; ++i) {
      points.emplace_back(u01(rng) * d.zeta_max,
                          d.vtol_low * std::pow(d.vtol_high / d.vtol_low, u01(rng)));
    }
    for (const auto& [zeta, vtol] : points) {
      detail::EiSolution warm, published;
      ASSERT_TRUE(detail::solve_ei(humps, zeta, vtol, detail::EiStart::automatic, warm))
          << humps << " " << zeta << " " << vtol;
      ASSERT_TRUE(detail::solve_ei(humps, zeta, vtol, detail::EiStart::published, published));
      EXPECT_LE(warm.newton_steps, 3) << "humps " << humps << " zeta " << zeta << " vtol " << vtol;
      ASSERT_EQ(warm.size, published.size);
      for (int k = 0; k < warm.size; ++k) {
        EXPECT_NEAR(warm.x[k], published.x[k], 1e-12)
            << "unknown " << k << " humps " << humps << " zeta " << zeta << " vtol " << vtol;
      }
    }
  }
}

// Just outside the warm start's domain the published start is used, as everywhere beyond it:
// the same shapers either side of each edge, continuous in ζ and V.
TEST(Design, EiFamilyContinuousAcrossTheWarmStartDomainEdges) {
  for (int humps = 1; humps <= 3; ++humps) {
    const detail::EiWarmStartDomain d = detail::ei_warm_start_domain(humps);
    const double zeta = d.zeta_max / 2, vtol = (d.vtol_low + d.vtol_high) / 2;
    struct Pair {
      Mode in, out;
      double vtol_in, vtol_out;
    };
    for (const Pair& p : {Pair{{5.0, d.zeta_max}, {5.0, d.zeta_max * (1 + 1e-9)}, vtol, vtol},
                          Pair{{5.0, zeta}, {5.0, zeta}, d.vtol_low, d.vtol_low * (1 - 1e-9)},
                          Pair{{5.0, zeta}, {5.0, zeta}, d.vtol_high, d.vtol_high * (1 + 1e-9)}}) {
      const Shaper in = ei_family(p.in, humps, p.vtol_in),
                   out = ei_family(p.out, humps, p.vtol_out);
      ASSERT_EQ(in.impulses.size(), out.impulses.size());
      for (std::size_t i = 0; i < in.impulses.size(); ++i) {
        EXPECT_NEAR(in.impulses[i].amplitude, out.impulses[i].amplitude, 1e-7) << humps;
        EXPECT_NEAR(in.impulses[i].time_s, out.impulses[i].time_s, 1e-7) << humps;
      }
    }
  }
}

// From 50 samples per period on, the grid EI is the plain split of the continuous one (the
// band check is skipped); just below, the check runs, and on a 1 kHz grid it keeps the split.
TEST(Design, EiFamilyGridRuleAtFiftySamplesPerPeriod) {
  for (int humps = 1; humps <= 3; ++humps) {
    for (double f : {20.0, 20.0 * (1 + 1e-9), 21.0}) {
      const Mode m{f, 0.05};
      EXPECT_EQ(ei_family(m, humps, 0.05, 1000.0), discretize(ei_family(m, humps, 0.05), m, 1000.0))
          << humps << " " << f;
    }
  }
}

TEST(Design, EiFamilyReportsWhereItEnds) {
  EXPECT_THROW(ei3(Mode{5.0, 0.28}, 0.05), NoResult);
  EXPECT_THROW(ei2(Mode{5.0, 0.5}, 0.2), NoResult);
}

TEST(Design, UndampedEiMatchesClosedForm) {
  const Mode m{2.0, 0.0};
  const Shaper s = ei(m, 0.05);
  ASSERT_EQ(s.impulses.size(), 3u);
  EXPECT_NEAR(s.impulses[0].amplitude, 1.05 / 4, 1e-10);
  EXPECT_NEAR(s.impulses[1].amplitude, 0.95 / 2, 1e-10);
  EXPECT_NEAR(s.impulses[1].time_s, 0.25, 1e-10);
  EXPECT_NEAR(s.impulses[2].time_s, 0.5, 1e-10);
  const Shaper s3 = ei3(m, 0.05);
  ASSERT_EQ(s3.impulses.size(), 5u);
  const double v = 0.05;
  EXPECT_NEAR(s3.impulses[0].amplitude, (1 + 3 * v + 2 * std::sqrt(2 * (v * v + v))) / 16, 1e-10);
  EXPECT_NEAR(s3.duration_s(), 1.0, 1e-10);
}

TEST(Design, DiscreteGridKeepsZeroVibration) {
  struct Case {
    double rate, f;
  };
  for (const Case c : {Case{33.0, 7.0}, Case{33.0, 13.0}, Case{250.0, 3.3}, Case{250.0, 14.0},
                       Case{1000.0, 7.77}, Case{1000.0, 13.1}}) {
    const Mode m{c.f, 0.01};
    for (const Shaper& s : {zv(m, c.rate), zvd(m, c.rate), mzv(m, c.rate)}) {
      EXPECT_LT(residual_vibration(s, m), 1e-9) << s.name << " " << c.rate << " Hz";
      EXPECT_EQ(s.sample_rate_hz, c.rate);
      EXPECT_NO_THROW(s.validate());  // every impulse on the grid, ΣA = 1
      EXPECT_TRUE(s.is_positive());
    }
    for (const Shaper& s : {ei(m, 0.05, c.rate), ei2(m, 0.05, c.rate)}) {
      EXPECT_NO_THROW(s.validate());
      EXPECT_TRUE(s.is_positive());
      if (c.rate < 250.0)
        continue;  // at 33 Hz the split reshapes the curve; si is the design there
      // With ≥ 7 samples per period the grid shaper keeps the continuous design's promise:
      // V ≤ vtol over the continuous design's insensitivity band, within 1 %.
      const Shaper continuous = s.name == "ei" ? ei(m, 0.05) : ei2(m, 0.05);
      const InsensitivityBand band = insensitivity_band(continuous, m, 0.05);
      for (double f = band.low_hz; f <= band.high_hz; f += 1e-3 * c.f) {
        ASSERT_LE(residual_vibration(s, Mode{f, m.damping_ratio}), 0.05 * 1.01)
            << s.name << " " << f;
      }
    }
  }
}

// Rounding impulse times to the grid (the naive way) leaves 0.3–3 % at these cases.
TEST(Design, RoundingToTheGridWouldLeaveVibration) {
  for (const auto& [rate, f] :
       std::vector<std::pair<double, double>>{{1000.0, 13.1}, {250.0, 5.3}}) {
    const Mode m{f, 0.01};
    Shaper rounded = zv(m);
    for (auto& p : rounded.impulses) p.time_s = std::round(p.time_s * rate) / rate;
    const double naive = residual_vibration(rounded, m);
    EXPECT_GT(naive, 3e-3) << rate << " Hz";
    EXPECT_LT(naive, 3e-2) << rate << " Hz";
    EXPECT_LT(residual_vibration(zv(m, rate), m), 1e-9);
  }
}

TEST(Design, MultiModeConvolutionSuppressesEveryMode) {
  DesignRequest r;
  r.kind = ShaperKind::zvd;
  r.modes = {{3.0, 0.02}, {11.5, 0.05}};
  r.sample_rate_hz = 500.0;
  const Shaper s = design(r);
  EXPECT_EQ(s.name, "zvd*zvd");
  EXPECT_EQ(s.modes.size(), 2u);
  for (const Mode& m : r.modes) EXPECT_LT(residual_vibration(s, m), 1e-9);
  EXPECT_NO_THROW(s.validate());
}

TEST(Design, RejectsBadInput) {
  EXPECT_THROW(zv(Mode{0.0, 0.01}), InvalidArgument);
  EXPECT_THROW(zv(Mode{NAN, 0.01}), InvalidArgument);
  EXPECT_THROW(zvd(Mode{INFINITY, 0.01}), InvalidArgument);
  EXPECT_THROW(zv(Mode{5.0, 1.0}), InvalidArgument);
  EXPECT_THROW(zv(Mode{5.0, -0.1}), InvalidArgument);
  EXPECT_THROW(ei(Mode{5.0, 0.01}, 0.0), InvalidArgument);
  EXPECT_THROW(ei(Mode{5.0, 0.01}, 1.0), InvalidArgument);
  EXPECT_THROW(ei2(Mode{5.0, 0.01}, NAN), InvalidArgument);
  EXPECT_THROW(zv_family(Mode{5.0, 0.01}, -1), InvalidArgument);
  EXPECT_THROW(parse_shaper_kind("zz"), InvalidArgument);
  EXPECT_THROW(design(DesignRequest{}), InvalidArgument);  // no modes
  try {
    zv(Mode{20.0, 0.01}, 33.0);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("Nyquist"), std::string::npos) << e.what();
  }
  try {
    parse_shaper_kind("zz");
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("zv, zvd, zvdd, zvddd, mzv, ei, ei2, ei3, si"),
              std::string::npos);
  }
  EXPECT_THROW(zv(Mode{5.0, 0.01}, -1.0), InvalidArgument);
  EXPECT_THROW(discretize(zv(Mode{5.0, 0.01}), Mode{5.0, 0.01}, 0.0), InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Specified insensitivity (SI)

namespace {

// Largest V of `s` over every band and damping of `spec`, checked independently of si()'s own
// scan: a uniform grid of 400 points per 1/duration in frequency and 9 dampings per range.
double worst_over(const Shaper& s, const SiSpec& spec) {
  double worst = 0.0;
  for (const SiBand& b : spec.bands) {
    const int nf = 2000 + static_cast<int>(400 * (b.high_hz - b.low_hz) * s.duration_s());
    const int nz = b.damping_high > b.damping_low ? 8 : 0;
    for (int j = 0; j <= nz; ++j) {
      const double z =
          nz ? b.damping_low + (b.damping_high - b.damping_low) * j / nz : b.damping_low;
      for (int i = 0; i <= nf; ++i) {
        const double f = b.low_hz + (b.high_hz - b.low_hz) * i / nf;
        worst = std::max(worst, residual_vibration(s, Mode{f, z}));
      }
    }
  }
  return worst;
}

SiSpec band_of(const Shaper& s, const Mode& m, double vtol, double rate) {
  const InsensitivityBand b = insensitivity_band(s, m, vtol);
  return SiSpec{{{b.low_hz, b.high_hz, m.damping_ratio, m.damping_ratio}}, vtol, rate};
}

}  // namespace

// Over the undamped EI's own band the SI is the EI (Singhose, Seering & Singer 1996: the SI
// for EI's insensitive range reduces to the EI): amplitudes (1+V)/4, (1−V)/2, (1+V)/4 at
// 0, τ/2, τ. The LP may split the middle impulse over neighbouring grid points, so impulses
// are grouped by time.
TEST(DesignSi, UndampedOverEiBandIsTheEi) {
  const Mode m{10.0, 0.0};
  const SiSpec spec = band_of(ei(m, 0.05), m, 0.05, 0.0);
  const Shaper s = si(spec);
  EXPECT_NEAR(s.duration_s(), 0.1, 1e-4);
  double a[3] = {0, 0, 0};
  for (const Impulse& p : s.impulses)
    a[std::clamp(static_cast<int>(std::lround(p.time_s / 0.05)), 0, 2)] += p.amplitude;
  EXPECT_NEAR(a[0], 1.05 / 4, 2e-3);
  EXPECT_NEAR(a[1], 0.95 / 2, 2e-3);
  EXPECT_NEAR(a[2], 1.05 / 4, 2e-3);
  EXPECT_LE(worst_over(s, spec), 0.05 * (1 + 1e-6));
}

// The acceptance: SI over a band as wide as EI's 5 % band is no longer than EI (one
// interval of the 60-interval grid allowed in continuous time, one sample on 1 kHz), and over
// f ± 35 % no longer than the 2-hump EI.
TEST(DesignSi, NoLongerThanTheEiFamilyOverTheirBands) {
  for (double zeta : {0.0, 0.02, 0.05}) {
    const Mode m{8.0, zeta};
    const Shaper e = ei(m, 0.05);
    const Shaper s = si(band_of(e, m, 0.05, 0.0));
    EXPECT_LE(s.duration_s(), e.duration_s() * (1 + 1.0 / 60)) << zeta;
    const Shaper e1k = ei(m, 0.05, 1000.0);
    const Shaper s1k = si(band_of(e, m, 0.05, 1000.0));
    EXPECT_LE(s1k.duration_s(), e1k.duration_s() + 1e-3 + 1e-12) << zeta;
    const SiSpec wide{{{0.65 * m.frequency_hz, 1.35 * m.frequency_hz, zeta, zeta}}, 0.05, 0.0};
    const Shaper s2 = si(wide);
    EXPECT_LE(s2.duration_s(), ei2(m, 0.05).duration_s()) << zeta;
    EXPECT_LE(worst_over(s2, wide), 0.05 * (1 + 1e-6));
  }
}

// Randomized: every SI result keeps V ≤ vtol over its bands and dampings, is positive, sums to
// one and lies on its grid; a narrower band never needs a longer shaper.
TEST(DesignSi, RandomSpecsMeetTheirTolerance) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double rates[] = {0.0, 33.0, 250.0, 1000.0};
  for (int i = 0; i < 16; ++i) {
    SiSpec spec;
    spec.vtol = 0.02 + 0.08 * u(rng);
    spec.sample_rate_hz = rates[i % 4];
    const double fc = 3.0 + 7.0 * u(rng), half = 0.05 + 0.25 * u(rng);
    const double z0 = 0.08 * u(rng), z1 = i % 2 ? z0 + 0.05 * u(rng) : z0;
    spec.bands = {{fc * (1 - half), fc * (1 + half), z0, z1}};
    if (spec.sample_rate_hz > 0 && spec.bands[0].high_hz >= 0.45 * spec.sample_rate_hz) continue;
    const Shaper s = si(spec);
    EXPECT_LE(worst_over(s, spec), spec.vtol * (1 + 1e-6)) << i;
    EXPECT_TRUE(s.is_positive());
    EXPECT_NO_THROW(s.validate());
    EXPECT_EQ(s.sample_rate_hz, spec.sample_rate_hz);
    EXPECT_EQ(s.name, "si");
    SiSpec narrower = spec;
    narrower.bands[0].low_hz += 0.3 * (fc - narrower.bands[0].low_hz);
    const double slack = spec.sample_rate_hz > 0 ? 1e-12 : 2e-4 * s.duration_s();
    EXPECT_LE(si(narrower).duration_s(), s.duration_s() + slack) << i;
  }
}

TEST(DesignSi, ImpulsesLieOnTheCommandGrid) {
  for (double rate : {33.0, 250.0, 1000.0}) {
    const SiSpec spec{{{5.0, 7.0, 0.02, 0.02}}, 0.05, rate};
    const Shaper s = si(spec);
    EXPECT_NO_THROW(s.validate());
    for (const Impulse& p : s.impulses) {
      EXPECT_NEAR(p.time_s * rate, std::round(p.time_s * rate), 1e-9) << rate;
    }
    EXPECT_LE(worst_over(s, spec), 0.05 * (1 + 1e-6)) << rate;
  }
}

// Two bands at once: one shaper covers both, and it is at least as long as the SI of either.
TEST(DesignSi, MultiBandCoversEveryBand) {
  const SiSpec both{{{4.0, 5.5, 0.02, 0.02}, {13.0, 17.0, 0.04, 0.04}}, 0.05, 500.0};
  const Shaper s = si(both);
  for (const SiBand& b : both.bands) {
    const SiSpec one{{b}, both.vtol, both.sample_rate_hz};
    EXPECT_LE(worst_over(s, one), 0.05 * (1 + 1e-6));
    EXPECT_GE(s.duration_s(), si(one).duration_s() - 1e-12);
  }
  EXPECT_EQ(s.modes.size(), 2u);
}

// A damping range is covered at both ends; designing for the middle damping alone is not.
TEST(DesignSi, DampingRangeCoversBothEnds) {
  const SiSpec range{{{8.0, 12.0, 0.0, 0.15}}, 0.03, 1000.0};
  const Shaper s = si(range);
  for (double z : {0.0, 0.075, 0.15}) {
    EXPECT_LE(worst_over(s, SiSpec{{{8.0, 12.0, z, z}}, 0.03, 1000.0}), 0.03 * (1 + 1e-6)) << z;
  }
  const Shaper mid = si(SiSpec{{{8.0, 12.0, 0.075, 0.075}}, 0.03, 1000.0});
  EXPECT_GT(worst_over(mid, range), 0.03 * 1.01);
}

// On a 33 Hz grid the discretised EI reshapes its humps (V up to 7 % and 14 % inside EI's band
// at 7 and 11 Hz); SI designed on the grid over the same band is shorter, or as long and more
// robust.
TEST(DesignSi, BeatsTheDiscretisedEiOnACoarseGrid) {
  for (double f : {5.0, 7.0, 9.0, 11.0}) {
    const Mode m{f, 0.01};
    const SiSpec spec = band_of(ei(m, 0.05), m, 0.05, 33.0);
    if (spec.bands[0].high_hz >= 16.5) continue;
    const Shaper grid_ei = discretize(ei(m, 0.05), m, 33.0);  // the plain split
    const Shaper s = si(spec);
    const double v_ei = worst_over(grid_ei, spec), v_si = worst_over(s, spec);
    EXPECT_LE(v_si, 0.05 * (1 + 1e-6)) << f;
    if (v_ei > 0.05 * (1 + 1e-6)) continue;  // the grid EI misses the spec; SI meets it
    EXPECT_TRUE(s.duration_s() < grid_ei.duration_s() - 1e-9 ||
                (std::abs(s.duration_s() - grid_ei.duration_s()) < 1e-9 && v_si < v_ei))
        << f;
  }
}

TEST(DesignSi, DesignRequestBuildsTheSpec) {
  DesignRequest r;
  r.kind = ShaperKind::si;
  r.modes = {{10.0, 0.03}};
  r.band_hz = Range{8.0, 12.0};
  r.damping_range = Range{0.01, 0.05};
  r.sample_rate_hz = 1000.0;
  const Shaper s = design(r);
  EXPECT_EQ(s.name, "si");
  EXPECT_EQ(s.modes, r.modes);
  EXPECT_EQ(s, [&] {
    Shaper direct = si(SiSpec{{{8.0, 12.0, 0.01, 0.05}}, 0.05, 1000.0});
    direct.modes = r.modes;
    return direct;
  }());
}

TEST(DesignSi, SpecToStringReproducesTheValue) {
  const SiSpec spec{{{8.0, 12.5, 0.01, 0.05}, {25.0, 35.0, 0.0, 0.0}}, 0.03, 1000.0};
  EXPECT_EQ(spec.to_string(),
            "SiSpec{{SiBand{8, 12.5, 0.01, 0.05}, SiBand{25, 35, 0, 0}}, 0.03, 1000}");
}

TEST(DesignSi, RejectsBadSpecs) {
  auto expect_message = [](const SiSpec& spec, const std::string& text) {
    try {
      si(spec);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    }
  };
  expect_message(SiSpec{{}, 0.05, 0.0}, "no frequency band");
  expect_message(SiSpec{{{12.0, 8.0, 0.0, 0.0}}, 0.05, 0.0},
                 "12..8 Hz must satisfy 0 < low < high");
  expect_message(SiSpec{{{8.0, 8.0, 0.0, 0.0}}, 0.05, 0.0}, "0 < low < high");
  expect_message(SiSpec{{{0.0, 8.0, 0.0, 0.0}}, 0.05, 0.0}, "0 < low < high");
  expect_message(SiSpec{{{-1.0, 8.0, 0.0, 0.0}}, 0.05, 0.0}, "0 < low < high");
  expect_message(SiSpec{{{NAN, 8.0, 0.0, 0.0}}, 0.05, 0.0}, "finite");
  expect_message(SiSpec{{{8.0, INFINITY, 0.0, 0.0}}, 0.05, 0.0}, "finite");
  expect_message(SiSpec{{{8.0, 12.0, -0.1, 0.0}}, 0.05, 0.0}, "damping range -0.1..0");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 1.0}}, 0.05, 0.0}, "0 ≤ low ≤ high < 1");
  expect_message(SiSpec{{{8.0, 12.0, 0.05, 0.01}}, 0.05, 0.0}, "0 ≤ low ≤ high < 1");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, NAN}}, 0.05, 0.0}, "damping range");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 0.0}}, 0.0, 0.0}, "tolerance 0 must be in [1e-05, 1)");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 0.0}}, 1.0, 0.0}, "must be in [1e-05, 1)");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 0.0}}, NAN, 0.0}, "must be in [1e-05, 1)");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 0.0}}, 1e-322, 0.0}, "tolerance 1e-322");
  expect_message(SiSpec{{{1e-4, 12.0, 0.0, 0.0}}, 0.05, 0.0}, "must lie within [0.001, 1e+06] Hz");
  expect_message(SiSpec{{{8.0, 2e6, 0.0, 0.0}}, 0.05, 0.0}, "must lie within");
  expect_message(SiSpec{{{0.01, 0.02, 0.0, 0.0}, {20.0, 30.0, 0.0, 0.0}}, 0.05, 0.0},
                 "span a ratio of 3000");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 0.0}}, 0.05, -5.0}, "sample rate -5 Hz");
  expect_message(SiSpec{{{8.0, 12.0, 0.0, 0.0}}, 0.05, 20.0}, "Nyquist frequency 10 Hz");
  expect_message(SiSpec{{{1.0, 2.0, 0.0, 0.0}, {8.0, 17.0, 0.0, 0.0}}, 0.05, 33.0},
                 "si band 8..17 Hz");
  // Valid but beyond the search: 20 periods of the lowest frequency cannot hold V ≤ 0.1 %
  // from 0.5 to 200 Hz.
  EXPECT_THROW(si(SiSpec{{{0.5, 200.0, 0.0, 0.0}}, 0.001, 0.0}), NoResult);
}

// The status form: a valid request no shaper meets comes back empty with the reason, which
// design() throws as NoResult; an invalid request throws in both forms.
TEST(DesignRequest, TryDesignSaysWhyNoShaperMeetsAValidRequest) {
  DesignRequest r;
  r.kind = ShaperKind::si;
  r.modes = {Mode{10.0, 0.0}};
  r.vtol = 0.001;
  r.band_hz = Range{0.5, 200.0};  // 20 periods of 0.5 Hz cannot hold 0.1 % up to 200 Hz
  const Outcome<Shaper> none = try_design(r);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message.find("si: no positive shaper"), std::string::npos) << none.message;
  try {
    (void)design(r);
    ADD_FAILURE() << "design() returned a shaper";
  } catch (const NoResult& e) {
    EXPECT_EQ(std::string(e.what()), none.message);
  }
  r.band_hz = Range{8.0, 12.0};
  r.vtol = 0.05;
  const Outcome<Shaper> some = try_design(r);
  ASSERT_TRUE(some.ok()) << some.message;
  EXPECT_TRUE(some.message.empty());
  EXPECT_EQ(*some.value, design(r));
  r.modes.clear();
  EXPECT_THROW((void)try_design(r), InvalidArgument);
}

// A wide band on a fine grid needs a long shaper and many cuts: the design stops at its work
// bound (counted operations, the same on every machine) with NoResult instead of running for
// tens of seconds (1 to 20 Hz at 1 kHz took 20 s before the bound).
TEST(DesignSi, StopsAtItsWorkBound) {
  try {
    si(SiSpec{{{1.0, 20.0, 0.0, 0.0}}, 0.05, 1000.0});
    ADD_FAILURE() << "the design finished within the bound";
  } catch (const NoResult& e) {
    EXPECT_NE(std::string(e.what()).find("more work than a design may take"), std::string::npos)
        << e.what();
  }
}

// On a coarse grid the EI family falls back to SI over the continuous band (design.hpp): the
// name stays, the band holds; on a fine grid the discretised shaper is kept as it is.
TEST(DesignSi, CoarseGridEiFamilyKeepsItsBand) {
  for (double f : {7.0, 11.0, 13.0}) {
    const Mode m{f, 0.01};
    for (int humps = 1; humps <= 2; ++humps) {
      const Shaper continuous = ei_family(m, humps, 0.05);
      const Shaper grid = ei_family(m, humps, 0.05, 33.0);
      EXPECT_EQ(grid.name, continuous.name);
      EXPECT_EQ(grid.modes, continuous.modes);
      EXPECT_NO_THROW(grid.validate());
      EXPECT_TRUE(grid.is_positive());
      SiSpec spec = band_of(continuous, m, 0.05, 33.0);
      spec.bands[0].high_hz = std::min(spec.bands[0].high_hz, 16.5 * (1 - 1e-3));
      EXPECT_LE(worst_over(grid, spec), 0.05 * 1.01) << f << " humps " << humps;
      // The plain split misses the band at these rates, which is why the fallback exists.
      if (humps == 1 && f != 13.0) {
        EXPECT_GT(worst_over(discretize(continuous, m, 33.0), spec), 0.05 * 1.01) << f;
      }
    }
  }
  const Mode m{7.0, 0.01};
  EXPECT_EQ(ei(m, 0.05, 1000.0), discretize(ei(m, 0.05), m, 1000.0));
}

// Every parameter that becomes an integer or an iteration count is range-checked: mode
// frequencies, the samples a grid shaper spans, the impulses of a multi-mode product, the
// tolerance, the points of a sensitivity curve.
TEST(Design, RangeChecksBeforeCastsAndLoops) {
  EXPECT_THROW(zv(Mode{1e308, 0.0}), InvalidArgument);
  EXPECT_THROW(zv(Mode{1e-300, 0.0}), InvalidArgument);
  EXPECT_THROW(ei(Mode{2e6, 0.0}), InvalidArgument);
  EXPECT_NO_THROW(zv(Mode{kMinDesignFrequencyHz, 0.0}));
  EXPECT_NO_THROW(zv(Mode{kMaxDesignFrequencyHz, 0.0}));
  // 500 s at 1e300 Hz: the sample index would overflow a long long.
  EXPECT_THROW(zv(Mode{1e-3, 0.0}, 1e300), InvalidArgument);
  EXPECT_THROW(discretize(zv(Mode{1e-3, 0.0}), Mode{1e-3, 0.0}, 1e300), InvalidArgument);
  EXPECT_NO_THROW(zv(Mode{1.0, 0.0}, 1e7));  // 5e6 samples
  EXPECT_THROW(ei(Mode{5.0, 0.0}, 1e-322), InvalidArgument);
  EXPECT_THROW(ei3(Mode{5.0, 0.0}, 9e-6), InvalidArgument);
  EXPECT_NO_THROW(ei(Mode{5.0, 0.0}, kMinVtol));

  DesignRequest r;
  r.kind = ShaperKind::zvd;
  for (int i = 0; i < 7; ++i) r.modes.push_back({2.0 + 1.37171 * i, 0.02});
  try {
    design(r);
    ADD_FAILURE() << "7 modes of zvd accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("7 modes of zvd make a shaper of up to 2187 impulses"),
              std::string::npos)
        << e.what();
  }
  r.modes.pop_back();
  EXPECT_EQ(design(r).impulses.size(), 729u);  // 6 modes: 3^6, none coincide
  // On a grid the product merges onto samples: bounded by the samples it spans instead.
  r.modes.assign(12, Mode{20.0, 0.0});
  r.kind = ShaperKind::zv;
  r.sample_rate_hz = 200.0;
  EXPECT_NO_THROW(design(r));

  const Shaper s = zv(Mode{5.0, 0.0});
  EXPECT_THROW(sensitivity_curve(s, 0.0, 1.0, 9.0, 2000000000), InvalidArgument);
  EXPECT_EQ(sensitivity_curve(s, 0.0, 1.0, 9.0, 2).size(), 2u);
}
