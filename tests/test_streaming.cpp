// Tests of the streaming shaper. Its own test binary, linked with the allocation counter
// (counting_allocator.hpp), to prove that the real-time path never allocates.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <numbers>
#include <random>

#include "counting_allocator.hpp"
#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/streaming.hpp"
#include "settle/trajectory.hpp"
#include "test_support.hpp"

using namespace settle;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

JointLimits limits_for(std::size_t joints) {
  const JointLimits cr16 = test::six_joint_limits();
  JointLimits l;
  for (std::size_t j = 0; j < joints; ++j) {
    l.velocity_rad_s.push_back(cr16.velocity_rad_s[j % 6]);
    l.acceleration_rad_s2.push_back(cr16.acceleration_rad_s2[j % 6]);
    l.jerk_rad_s3.push_back(cr16.jerk_rad_s3[j % 6]);
  }
  return l;
}

Shaper random_grid_shaper(std::mt19937_64& rng, double rate) {
  static constexpr ShaperKind kinds[] = {ShaperKind::zv,  ShaperKind::zvd, ShaperKind::zvdd,
                                         ShaperKind::mzv, ShaperKind::ei,  ShaperKind::ei2,
                                         ShaperKind::ei3};
  std::uniform_int_distribution<std::size_t> kind(0, std::size(kinds) - 1);
  std::uniform_real_distribution<double> f(2.0, std::min(15.0, rate / 4)), z(0.0, 0.15);
  DesignRequest d;
  d.kind = kinds[kind(rng)];
  d.modes = {{f(rng), z(rng)}};
  d.sample_rate_hz = rate;
  return design(d);
}

std::vector<double> column(const JointTrajectory& t, std::size_t k) {
  std::vector<double> row(t.joints());
  const std::size_t kk = std::min(k, t.samples() - 1);
  for (std::size_t j = 0; j < t.joints(); ++j) row[j] = t.positions_rad[j][kk];
  return row;
}

}  // namespace

// The streaming filter reproduces offline shaping of the same samples, with shaper switches at
// random ticks (at rest or mid-motion), for random joint counts, rates, paths and shapers.
TEST(Streaming, MatchesOfflineShapingOnTheSameGrid) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> pos(-60.0, 60.0), dwell(0.0, 0.2);
  double worst = 0.0;
  for (int rep = 0; rep < 36; ++rep) {
    // 1 … 9 joints: every compiled joint count (1 … 8) and the generic loop (9).
    const std::size_t joints = 1 + static_cast<std::size_t>(rep) % 9;
    const double rate = std::array{125.0, 250.0, 500.0, 1000.0}[static_cast<std::size_t>(rep) % 4];
    PathRequest req;
    const int stops = 2 + rep % 3;
    for (int w = 0; w < stops; ++w) {
      std::vector<double> q(joints);
      for (double& x : q) x = pos(rng) * kDeg;
      req.waypoints_rad.push_back(q);
    }
    req.limits = limits_for(joints);
    req.profile = rep % 2 ? Profile::scurve : Profile::trapezoid;
    req.dwell_s = dwell(rng);
    const JointTrajectory input = resample(plan_path(req).trajectory, rate);
    const std::size_t segments = 1 + static_cast<std::size_t>(rep) % 3;
    std::vector<Shaper> shapers;
    for (std::size_t s = 0; s < segments; ++s) shapers.push_back(random_grid_shaper(rng, rate));
    // Switch before ticks k_1 < k_2 < …; offline, segment s then starts at the input time of
    // tick k_s − 1 (the last input of the previous segment).
    std::uniform_int_distribution<std::size_t> tick(1, input.samples() - 1);
    std::vector<std::size_t> switches;
    while (switches.size() + 1 < segments) {
      const std::size_t k = tick(rng);
      if (std::find(switches.begin(), switches.end(), k) == switches.end()) switches.push_back(k);
    }
    std::sort(switches.begin(), switches.end());
    // (The first segment shapes everything before the second; its own start only orders it.)
    std::vector<SegmentShaper> segs{{input.time_s.front() - 1.0, shapers[0]}};
    for (std::size_t s = 1; s < segments; ++s)
      segs.push_back({input.time_s[switches[s - 1] - 1], shapers[s]});
    ShapeOptions o;
    o.sample_rate_hz = rate;
    const ShapeResult offline = shape(input, segs, o);

    StreamingConfig cfg;
    cfg.joints = joints;
    cfg.sample_rate_hz = rate;
    cfg.max_delay_samples = 1100;  // ei3 at 2 Hz and 1 kHz: 2 damped periods, ≤ 1012 samples
    StreamingShaper filter(cfg, shapers[0], column(input, 0));
    std::vector<double> out(joints);
    std::size_t next = 0;
    for (std::size_t k = 0; k < offline.trajectory.samples(); ++k) {
      if (next < switches.size() && switches[next] == k) {
        ASSERT_TRUE(filter.next_segment(shapers[next + 1]));
        ++next;
      }
      ASSERT_TRUE(filter.step(column(input, k), out));
      for (std::size_t j = 0; j < joints; ++j) {
        const double diff = std::abs(out[j] - offline.trajectory.positions_rad[j][k]);
        worst = std::max(worst, diff);
        ASSERT_LE(diff, 1e-12) << "rep " << rep << " tick " << k << " joint " << j;
      }
    }
    for (std::size_t j = 0; j < joints; ++j) EXPECT_EQ(out[j], req.waypoints_rad.back()[j]);
  }
  RecordProperty("worst_difference", std::to_string(worst));
}

// Against the plain sparse convolution y[k] = Σ A_i q[k − d_i], written here independently.
TEST(Streaming, IsTheSparseConvolution) {
  std::mt19937_64 rng(test::seed());
  std::normal_distribution<double> noise(0.0, 1.0);
  const Shaper s = ei2(Mode{9.0, 0.03}, 0.05, 500.0);
  std::vector<double> q(3000);
  for (double& x : q) x = noise(rng);
  StreamingConfig cfg;
  cfg.joints = 1;
  cfg.sample_rate_hz = 500.0;
  cfg.max_delay_samples = 200;
  StreamingShaper filter(cfg, s, std::vector<double>{q[0]});
  double y = 0.0;
  for (std::size_t k = 0; k < q.size(); ++k) {
    ASSERT_TRUE(filter.step(std::span<const double>(&q[k], 1), std::span<double>(&y, 1)));
    double want = 0.0;
    for (const Impulse& p : s.impulses) {
      const auto d = static_cast<std::size_t>(std::llround(p.time_s * 500.0));
      want += p.amplitude * (k >= d ? q[k - d] : q[0]);
    }
    ASSERT_NEAR(y, want, 1e-12) << k;
  }
}

// Whatever happened before, once the input rests the output settles on it bit for bit.
TEST(Streaming, SettlesOnTheLastInputExactly) {
  std::mt19937_64 rng(test::seed());
  std::normal_distribution<double> noise(0.0, 1.0);
  StreamingConfig cfg;
  cfg.joints = 4;
  StreamingShaper filter(cfg, zvd(Mode{5.0, 0.05}, 1000.0), std::vector<double>(4, 0.0));
  std::vector<double> in(4), out(4);
  for (int k = 0; k < 1500; ++k) {
    for (double& x : in) x = noise(rng);
    if (k == 400) {
      ASSERT_TRUE(filter.next_segment(ei(Mode{7.0, 0.0}, 0.05, 1000.0)));
    }
    if (k == 700) {
      ASSERT_TRUE(filter.next_segment(zv(Mode{3.0, 0.1}, 1000.0)));
    }
    ASSERT_TRUE(filter.step(in, out));
  }
  for (int k = 0; k < 500; ++k) ASSERT_TRUE(filter.step(in, out));
  EXPECT_EQ(out, in);
  EXPECT_EQ(filter.active_segments(), 1u);
}

// Switching at the stops of a path (the intended use: one shaper per stop pose) never steps
// further between ticks than the unshaped command does.
TEST(Streaming, SwitchingAtStopsNeverJumps) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> pos(-60.0, 60.0);
  for (int rep = 0; rep < 6; ++rep) {
    const double rate = rep % 2 ? 125.0 : 1000.0;
    const std::vector<Shaper> shapers{random_grid_shaper(rng, rate), random_grid_shaper(rng, rate),
                                      random_grid_shaper(rng, rate)};
    PathRequest req;
    req.limits = test::six_joint_limits();
    for (int w = 0; w < 4; ++w) {
      std::vector<double> q(6);
      for (double& x : q) x = pos(rng) * kDeg;
      req.waypoints_rad.push_back(q);
    }
    // Each stop lasts as long as the longest shaper rings: the shaped moves do not overlap.
    for (const Shaper& s : shapers) req.dwell_s = std::max(req.dwell_s, s.duration_s());
    const PlannedPath path = plan_path(req);
    const JointTrajectory input = resample(path.trajectory, rate);
    StreamingConfig cfg;
    cfg.sample_rate_hz = rate;
    cfg.max_delay_samples = 1100;
    StreamingShaper filter(cfg, shapers[0], column(input, 0));
    const std::vector<Shaper> next{shapers[1], shapers[2]};
    std::vector<double> out(6), previous = column(input, 0);
    std::vector<double> step_in(6, 0.0), step_out(6, 0.0);
    std::size_t switched = 0;
    for (std::size_t k = 0; k < input.samples() + cfg.max_delay_samples; ++k) {
      const double t = input.start_time_s() + static_cast<double>(k) / rate;
      // The first tick after an arrival starts the next segment.
      if (switched < 2 && t > path.arrival_times_s[switched]) {
        ASSERT_TRUE(filter.next_segment(next[switched]));
        ++switched;
      }
      const std::vector<double> in = column(input, k);
      ASSERT_TRUE(filter.step(in, out));
      for (std::size_t j = 0; j < 6; ++j) {
        if (k > 0) step_in[j] = std::max(step_in[j], std::abs(in[j] - column(input, k - 1)[j]));
        step_out[j] = std::max(step_out[j], std::abs(out[j] - previous[j]));
      }
      previous = out;
    }
    for (std::size_t j = 0; j < 6; ++j) {
      EXPECT_LE(step_out[j], step_in[j] * (1 + 1e-12)) << "rep " << rep << " joint " << j;
      EXPECT_EQ(out[j], req.waypoints_rad.back()[j]);
    }
  }
}

// The proof for the real-time path: after setup, step(), next_segment() and reset() make no
// allocation of any kind (every operator new form, malloc, calloc, realloc, aligned_alloc),
// on every path of step(): the fast single-segment kernel and the superposition of several
// segments, for every joint count with its own kernel (1 to 8) and the generic one (9, 13),
// and the refused call with wrong span sizes.
TEST(Streaming, NoAllocationAfterSetup) {
  test::start_counting_allocations();
  const long made = test::allocate_one_of_each();
  ASSERT_EQ(test::stop_counting_allocations(), made) << "the allocation counter misses some";

  const Shaper a = zvd(Mode{6.0, 0.02}, 1000.0), b = ei3(Mode{9.0, 0.05}, 0.05, 1000.0);
  for (std::size_t joints : {1, 2, 3, 4, 5, 6, 7, 8, 9, 13}) {
    StreamingConfig cfg;
    cfg.joints = joints;
    StreamingShaper filter(cfg, a, std::vector<double>(joints, 0.1));
    std::vector<double> in(joints), out(joints), too_short(joints - 1), too_long(joints + 1);
    const std::vector<double> home(joints, 0.2);
    bool use_b = true;
    long refused = 0;
    test::start_counting_allocations();
    for (int k = 0; k < 6000; ++k) {
      for (std::size_t j = 0; j < joints; ++j) in[j] = std::sin(1e-3 * k + static_cast<double>(j));
      // Switches every 150 ticks, faster than a shaper rings out: several segments at once
      // (the superposition path), then a long stretch on one (the fast path).
      if (k < 3000 && k % 150 == 0) {
        if (filter.next_segment(use_b ? b : a)) use_b = !use_b;
      }
      if (k == 4321) filter.reset(home);
      if (k % 1000 == 7) {
        refused += !filter.step(too_short, out);
        refused += !filter.step(in, too_long);
      }
      filter.step(in, out);
    }
    EXPECT_EQ(test::stop_counting_allocations(), 0) << joints << " joints";
    EXPECT_EQ(refused, 12) << joints << " joints";
  }
}

TEST(Streaming, RefusesANewSegmentWhileFull) {
  StreamingConfig cfg;
  cfg.joints = 1;
  cfg.max_segments = 2;
  const Shaper s = zv(Mode{5.0, 0.0}, 1000.0);  // 100 samples
  StreamingShaper filter(cfg, s, std::vector<double>{0.0});
  double in = 0.0, out = 0.0;
  auto tick = [&] { ASSERT_TRUE(filter.step({&in, 1}, {&out, 1})); };
  tick();
  EXPECT_TRUE(filter.next_segment(s));
  EXPECT_EQ(filter.active_segments(), 2u);
  EXPECT_TRUE(filter.next_segment(s));  // no input since: replaces the new segment's shaper
  tick();
  EXPECT_FALSE(filter.next_segment(s));  // both slots ringing
  for (int k = 0; k < 100; ++k) tick();
  EXPECT_EQ(filter.active_segments(), 1u);
  EXPECT_TRUE(filter.next_segment(s));
  // Before any input a new shaper simply replaces the first.
  filter.reset(std::vector<double>{1.0});
  EXPECT_TRUE(filter.next_segment(zvd(Mode{5.0, 0.0}, 1000.0)));
  EXPECT_EQ(filter.active_segments(), 1u);
  EXPECT_EQ(filter.delay_samples(), 200u);
  EXPECT_EQ(filter.ticks(), 0);
}

TEST(Streaming, RejectsBadInput) {
  const Shaper s = zv(Mode{5.0, 0.0}, 1000.0);
  const std::vector<double> six(6, 0.0);
  StreamingConfig cfg;
  EXPECT_EQ(cfg.to_string(), "StreamingConfig{6, 1000, 1000, 32, 4}");
  EXPECT_NO_THROW(StreamingShaper(cfg, s, six));
  auto bad_config = [&](auto edit) {
    StreamingConfig c;
    edit(c);
    EXPECT_THROW(StreamingShaper(c, s, six), InvalidArgument) << c.to_string();
  };
  bad_config([](StreamingConfig& c) { c.joints = 0; });
  bad_config([](StreamingConfig& c) { c.sample_rate_hz = 0; });
  bad_config([](StreamingConfig& c) { c.sample_rate_hz = NAN; });
  bad_config([](StreamingConfig& c) { c.max_impulses = 0; });
  bad_config([](StreamingConfig& c) { c.max_segments = 0; });
  bad_config([](StreamingConfig& c) { c.max_delay_samples = 20'000'000; });
  bad_config([](StreamingConfig& c) { c.max_delay_samples = 99; });  // zv needs 100
  bad_config([](StreamingConfig& c) { c.max_impulses = 1; });
  EXPECT_THROW(StreamingShaper(cfg, s, std::vector<double>(5, 0.0)), InvalidArgument);
  EXPECT_THROW(StreamingShaper(cfg, s, std::vector<double>{0, 0, 0, NAN, 0, 0}), InvalidArgument);
  // Shapers not on the filter's grid.
  EXPECT_THROW(StreamingShaper(cfg, zv(Mode{5.0, 0.0}), six), InvalidArgument);
  try {
    StreamingShaper(cfg, zv(Mode{5.0, 0.0}, 500.0), six);
    FAIL();
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(),
                 "shaper 'zv' is designed for 500 Hz; the streaming filter runs at 1000 Hz: "
                 "design it with sample_rate_hz = 1000");
  }
  StreamingShaper filter(cfg, s, six);
  Shaper off_grid = s;
  off_grid.impulses[1].time_s = 0.1004;
  EXPECT_THROW((void)filter.next_segment(off_grid), InvalidArgument);
  Shaper unnormalised = s;
  unnormalised.impulses[1].amplitude = 0.6;
  EXPECT_THROW((void)filter.next_segment(unnormalised), InvalidArgument);
  Shaper unsorted = s;
  std::swap(unsorted.impulses[0], unsorted.impulses[1]);
  EXPECT_THROW((void)filter.next_segment(unsorted), InvalidArgument);
  Shaper empty = s;
  empty.impulses.clear();
  EXPECT_THROW((void)filter.next_segment(empty), InvalidArgument);
  EXPECT_THROW((void)filter.next_segment(zv(Mode{0.4, 0.0}, 1000.0)), InvalidArgument);  // 1250
  EXPECT_EQ(filter.delay_samples(), 100u);  // unchanged by the refusals
  // Wrong sizes in the loop: refused without touching anything.
  std::vector<double> in(6, 1.0), out(6, -7.0), short_out(5);
  EXPECT_FALSE(filter.step(std::vector<double>(5, 1.0), out));
  EXPECT_FALSE(filter.step(in, short_out));
  EXPECT_EQ(out, std::vector<double>(6, -7.0));
  EXPECT_EQ(filter.ticks(), 0);
  EXPECT_THROW(filter.reset(std::vector<double>(7, 0.0)), InvalidArgument);
  // In place works: input and output may be the same array.
  EXPECT_TRUE(filter.step(in, in));
  EXPECT_EQ(in[0], 0.5);  // half the step at the first impulse
}
