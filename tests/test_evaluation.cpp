// Evaluation of shapers on the twin: run_move / compare_shapers metrics and their contract.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>

#include "../src/random_detail.hpp"  // the random poses' fixed uniform mapping
#include "settle/error.hpp"
#include "settle/evaluation.hpp"
#include "settle/twin.hpp"
#include "test_support.hpp"

namespace settle {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

using test::deg;

MoveOptions short_options() {
  MoveOptions o;
  o.record_s = 1.2;
  o.seed = test::seed();
  return o;
}

// A 30° J2/J3 move of the CR16 with 8 kg to the paper's Table 5 point 60/30/60/0, where the
// second mode is not near twice the first (near 2f, e.g. at 0/30/0/0 with 10.4 and 19.7 Hz,
// every ZV/ZVD/EI shaper of the first mode has V = 1 at the second, which then dominates).
MoveSpec cr16_move() {
  return {deg({0, 30, 0, 60, 0, 0}), deg({0, 60, 30, 60, 0, 0}), 8.0};
}

}  // namespace

TEST(Evaluation, ZvdFromTheModalTruthRemovesNinetyPercent) {
  // The ZVD shaper designed at the command rate from the twin's own first mode at the target
  // pose must cancel the residual vibration of that mode: ≥ 90 % reduction of the peak (what
  // is left is the higher modes the single-mode shaper does not target, and sensor noise).
  // Without the drives' hysteresis, whose stiffness depends on the vibration's amplitude, so
  // that the modal analysis is the exact truth.
  const MoveSpec move = cr16_move();
  const RobotDescription d = without_drive_effects(read_robot_description("cr16"));
  const Robot robot(d, default_payload(d, move.payload_kg));
  const MoveOptions o = short_options();
  const Mode truth = robot.modes(move.to_rad).modes.front().to_mode();
  const std::vector<MoveMetrics> runs =
      compare_shapers(robot, move, {zvd(truth, o.command_rate_hz)}, o);
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_GT(runs[0].peak_residual_mps2, 0.2) << "the unshaped move must vibrate visibly";
  EXPECT_GE(reduction(runs[0], runs[1]), 0.90)
      << "unshaped " << runs[0].peak_residual_mps2 << " shaped " << runs[1].peak_residual_mps2;
  // The shaped run settles (below 10 % of the unshaped peak) well before the unshaped one.
  EXPECT_TRUE(runs[1].settled);
  EXPECT_LT(runs[1].settle_time_s, runs[0].settle_time_s);
}

TEST(Evaluation, MetricsAreConsistent) {
  const MoveSpec move = cr16_move();
  const Robot robot = load_robot("cr16", move.payload_kg);
  const MoveOptions o = short_options();
  const Mode truth = robot.modes(move.to_rad).modes.front().to_mode();
  const Shaper s = ei(truth, 0.05, o.command_rate_hz);
  const std::vector<MoveMetrics> runs = compare_shapers(robot, move, {s}, o);
  const MoveMetrics& u = runs[0];
  const MoveMetrics& m = runs[1];
  EXPECT_EQ(u.shaper, "none");
  EXPECT_EQ(m.shaper, s.name);
  EXPECT_EQ(u.delay_s, 0.0);
  EXPECT_DOUBLE_EQ(m.delay_s, s.duration_s());
  // Same move, same unshaped end: equal move times; total = move + settle.
  EXPECT_DOUBLE_EQ(u.move_time_s, m.move_time_s);
  EXPECT_DOUBLE_EQ(m.total_time_s, m.move_time_s + m.settle_time_s);
  // Shaped runs are judged against 10 % of the unshaped peak.
  EXPECT_NEAR(u.threshold_mps2, 0.1 * u.peak_residual_mps2, 1e-12);
  EXPECT_DOUBLE_EQ(m.threshold_mps2, u.threshold_mps2);
  // The shaped command still decelerates during the delay, so it cannot have settled sooner.
  EXPECT_GE(m.settle_time_s, 0.5 * m.delay_s);
  // Peak = the trace's maximum after the shaped end; the trace is time-ordered.
  double peak = 0;
  for (std::size_t i = 0; i < m.trace_time_s.size(); ++i) {
    if (i) {
      EXPECT_GT(m.trace_time_s[i], m.trace_time_s[i - 1]);
    }
    if (m.trace_time_s[i] >= m.delay_s) peak = std::max(peak, m.trace_mps2[i]);
  }
  EXPECT_DOUBLE_EQ(peak, m.peak_residual_mps2);
  EXPECT_NEAR(m.trace_time_s.back(), o.record_s, o.block_s + 1e-3);
  EXPECT_LT(m.trace_time_s.front(), -0.9 * m.move_time_s);
}

TEST(Evaluation, PercentileInterpolates) {
  EXPECT_DOUBLE_EQ(percentile({3, 1, 2}, 0.5), 2.0);
  EXPECT_DOUBLE_EQ(percentile({0, 10}, 0.1), 1.0);
  EXPECT_TRUE(std::isnan(percentile({}, 0.5)));
}

TEST(Evaluation, ShapersFollowThePrediction) {
  ModePrediction p;
  p.frequency_hz = 10;
  p.damping_ratio = 0.01;
  p.frequency_std_hz = 0.2;
  p.damping_std = 0.002;
  const std::vector<Shaper> s = evaluation_shapers({&p, 1}, 500);
  ASSERT_EQ(s.size(), 6u);
  EXPECT_EQ(s[0].name, "zv");
  EXPECT_EQ(s[3].name, "ei2");
  EXPECT_EQ(s[4].name, "ei3");
  EXPECT_EQ(s[5].name, "si");
  // Every shaper lies on the command grid; SI holds V ≤ 5 % at the band edges f ± 2σ.
  for (const Shaper& x : s) EXPECT_DOUBLE_EQ(x.sample_rate_hz, 500);
  EXPECT_LE(residual_vibration(s[5], Mode{9.6, 0.006}), 0.05 + 1e-6);
  EXPECT_LE(residual_vibration(s[5], Mode{10.4, 0.014}), 0.05 + 1e-6);
  EXPECT_LT(residual_vibration(s[0], p.mode()), 1e-9);
  EXPECT_THROW(evaluation_shapers({}, 500), InvalidArgument);
}

TEST(Evaluation, ShapersCancelEveryPredictedMode) {
  ModePrediction first, second;
  first.frequency_hz = 10;
  first.damping_ratio = 0.01;
  first.frequency_std_hz = 0.2;
  first.damping_std = 0.002;
  second = first;
  second.frequency_hz = 19;
  second.damping_ratio = 0.02;
  second.frequency_std_hz = 0.19;
  const std::vector<ModePrediction> both{first, second};
  const std::vector<Shaper> s = evaluation_shapers(both, 1000);
  ASSERT_EQ(s.size(), 6u);
  // A single-mode ZV at 10 Hz leaves a 19 Hz mode almost untouched; the two-mode ZV does not.
  const std::vector<Shaper> one = evaluation_shapers({&first, 1}, 1000);
  EXPECT_GT(residual_vibration(one[0], second.mode()), 0.9);
  for (std::size_t k = 0; k < 5; ++k) {
    EXPECT_LT(residual_vibration(s[k], first.mode()), 0.051) << s[k].name;
    EXPECT_LT(residual_vibration(s[k], second.mode()), 0.051) << s[k].name;
  }
  // SI holds 5 % over ±2σ of both modes, damping over both ranges.
  for (double f : {9.6, 10.4}) EXPECT_LE(residual_vibration(s[5], Mode{f, 0.008}), 0.05 + 1e-6);
  for (double f : {18.62, 19.38}) EXPECT_LE(residual_vibration(s[5], Mode{f, 0.021}), 0.05 + 1e-6);
  ModePrediction bad = first;
  bad.frequency_hz = -1;
  EXPECT_THROW(evaluation_shapers(std::vector<ModePrediction>{first, bad}, 1000), InvalidArgument);
}

TEST(Evaluation, BadInputIsRejected) {
  const MoveSpec move = cr16_move();
  const Robot robot = load_robot("cr16", move.payload_kg);
  MoveOptions o = short_options();
  o.command_rate_hz = 0;
  EXPECT_THROW(run_move(robot, move, std::nullopt, o), InvalidArgument);
  o = short_options();
  o.record_s = -1;
  EXPECT_THROW(run_move(robot, move, std::nullopt, o), InvalidArgument);
  o = short_options();
  MoveSpec bad = move;
  bad.to_rad[2] = 170 * kDeg;  // J3 is limited to ±160°
  EXPECT_THROW(run_move(robot, bad, std::nullopt, o), InvalidArgument);
  bad = move;
  bad.payload_kg = 4;
  EXPECT_THROW(run_move(robot, bad, std::nullopt, o), InvalidArgument);
  bad = move;
  bad.to_rad.pop_back();
  EXPECT_THROW(run_move(robot, bad, std::nullopt, o), InvalidArgument);
  EXPECT_THROW(run_move(robot, move, std::nullopt, o, std::nan("")), InvalidArgument);
  // A shaper longer than the record cannot be judged.
  const Shaper slow = zvd(Mode{0.5, 0.0}, 500);
  EXPECT_THROW(run_move(robot, move, slow, o), InvalidArgument);
  EvaluationOptions e;
  e.poses = 0;
  EXPECT_THROW(e.validate(), InvalidArgument);
  e = {};
  e.modes = 0;
  EXPECT_THROW(e.validate(), InvalidArgument);
  e.modes = 5;
  EXPECT_THROW(e.validate(), InvalidArgument);
  e = {};
  e.payload_min_kg = 5;
  e.payload_max_kg = 1;
  EXPECT_THROW(e.validate(), InvalidArgument);
}

namespace {

// A quadratic model of the twin's first mode over a small grid of axes 2 and 3 (payloads 0 and
// 16 kg): what evaluate() needs, fitted in a few milliseconds.
QuadraticPoseModel small_model() {
  const RobotDescription d = read_robot_description("cr16");
  CalibrationDataset ds;
  for (double m : {0.0, 16.0}) {
    const Robot robot(d, default_payload(d, m));
    for (double q2 : {10.0, 30.0, 50.0})
      for (double q3 : {20.0, 50.0, 80.0}) {
        CalibrationSample s;
        s.pose_rad = {0, q2 * kDeg, q3 * kDeg, 0, 90 * kDeg, 0};
        s.payload_kg = m;
        const ElasticMode mode =
            robot.modes(std::vector<double>(s.pose_rad.begin(), s.pose_rad.end())).modes.front();
        s.frequency_hz = mode.frequency_hz;
        s.damping_ratio = mode.damping_ratio;
        ds.samples.push_back(s);
      }
  }
  return fit_quadratic(ds);
}

}  // namespace

TEST(Evaluation, RandomPosesUseAFixedUniformMapping) {
  // The random poses are drawn from std::mt19937_64 (a sequence the standard fixes) through
  // settle's own mapping to [0, 1), so a seed gives the same poses with every standard library.
  EXPECT_EQ(detail::unit_interval(0), 0.0);
  EXPECT_EQ(detail::unit_interval(std::uint64_t{1} << 63), 0.5);
  EXPECT_EQ(detail::unit_interval(std::numeric_limits<std::uint64_t>::max()),
            std::nextafter(1.0, 0.0));  // x·2⁻⁶⁴ rounds to 1 here
  const std::uint64_t seed = test::seed();
#ifdef __GLIBCXX__
  // With libstdc++ it is the value std::uniform_real_distribution gave (the numbers published
  // in docs/ were drawn that way).
  std::mt19937_64 a(seed), b(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 100000; ++i) ASSERT_EQ(detail::unit_interval(a()), unit(b)) << i;
#endif
  std::mt19937_64 g(seed);
  double sum = 0.0;
  for (int i = 0; i < 100000; ++i) {
    const double u = detail::unit_interval(g());
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  EXPECT_NEAR(sum / 100000, 0.5, 5 * std::sqrt(1.0 / 12 / 100000));
}

TEST(Evaluation, EvaluateRunsEveryShaperAndIsDeterministic) {
  const QuadraticPoseModel model = small_model();
  EvaluationOptions o;
  o.poses = 2;
  o.seed = test::seed();
  o.move.record_s = 1.0;
  o.move.keep_trace = false;
  o.threads = 1;
  const EvaluationResult a = evaluate("cr16", model, o);
  ASSERT_EQ(a.cases.size(), 2u);
  ASSERT_EQ(a.summary.size(), evaluation_shaper_names().size());
  const TrainingRange& range = model.training_range();
  for (const EvaluationCase& c : a.cases) {
    ASSERT_EQ(c.runs.size(), evaluation_shaper_names().size());
    EXPECT_EQ(c.runs[0].shaper, "none");
    // The quadratic model describes one mode: the shapers are designed for it alone.
    ASSERT_EQ(c.shaped_modes.size(), 1u);
    EXPECT_EQ(c.shaped_modes[0], c.prediction);
    EXPECT_EQ(c.runs[4].shaper, "ei2");
    EXPECT_GT(c.runs[4].delay_s, c.runs[3].delay_s);  // EI2 is longer than EI
    // Targets lie in the training range of the varied inputs, payloads in [0, 16].
    for (std::size_t j : {1u, 2u}) {
      EXPECT_GE(c.move.to_rad[j], range.inputs[j].min - 1e-12);
      EXPECT_LE(c.move.to_rad[j], range.inputs[j].max + 1e-12);
    }
    EXPECT_GE(c.move.payload_kg, 0.0);
    EXPECT_LE(c.move.payload_kg, 16.0);
  }
  for (std::size_t k = 0; k < a.summary.size(); ++k)
    EXPECT_EQ(a.summary[k].shaper, evaluation_shaper_names()[k]);
  // The same seed gives the same result, whatever the thread count.
  o.threads = 2;
  const EvaluationResult b = evaluate("cr16", model, o);
  EXPECT_EQ(a, b);
  EXPECT_EQ(a.to_string(), b.to_string());
}

TEST(Evaluation, ResumedRunIsTheUninterruptedOne) {
  // Each finished case reaches on_case in run order whatever the thread count; given back the
  // first ones as `resume`, a run evaluates only the rest and returns the uninterrupted result.
  const QuadraticPoseModel model = small_model();
  EvaluationOptions o;
  o.poses = 3;
  o.seed = test::seed();
  o.move.record_s = 1.0;
  o.move.keep_trace = false;
  o.threads = 2;
  std::vector<std::size_t> order;
  std::vector<EvaluationCase> journal;
  o.on_case = [&](std::size_t index, const EvaluationCase& c) {
    order.push_back(index);
    journal.push_back(c);
  };
  const EvaluationResult whole = evaluate("cr16", model, o);
  EXPECT_EQ(order, (std::vector<std::size_t>{0, 1, 2}));
  EXPECT_EQ(journal, whole.cases);
  // Interrupted after the first case, resumed on one thread.
  order.clear();
  o.resume = {journal.front()};
  o.threads = 1;
  const EvaluationResult resumed = evaluate("cr16", model, o);
  EXPECT_EQ(order, (std::vector<std::size_t>{1, 2}));
  EXPECT_EQ(resumed, whole);
}

TEST(Evaluation, ResumeRefusesCasesOfAnotherRun) {
  const QuadraticPoseModel model = small_model();
  EvaluationOptions o;
  o.poses = 1;
  o.seed = test::seed();
  o.move.record_s = 1.0;
  o.move.keep_trace = false;
  o.threads = 1;
  const EvaluationResult r = evaluate("cr16", model, o);
  const EvaluationCase done = r.cases.front();
  // Every case finished: nothing runs again.
  o.resume = {done};
  o.on_case = [](std::size_t, const EvaluationCase&) { ADD_FAILURE() << "a finished case ran"; };
  EXPECT_EQ(evaluate("cr16", model, o), r);
  o.on_case = {};
  o.resume = {done, done};  // more cases than poses
  EXPECT_THROW(evaluate("cr16", model, o), InvalidData);
  o.resume = {done};
  o.seed += 1;  // another seed draws another move
  EXPECT_THROW(evaluate("cr16", model, o), InvalidData);
  o.seed -= 1;
  o.payload_error = 0.5;  // the model told another payload predicts other modes
  EXPECT_THROW(evaluate("cr16", model, o), InvalidData);
  o.payload_error = 0.0;
  EvaluationCase cut = done;
  cut.runs.pop_back();  // a run of a method missing
  o.resume = {cut};
  EXPECT_THROW(evaluate("cr16", model, o), InvalidData);
  // An exception of on_case ends the run with it.
  o.resume = {};
  o.poses = 2;
  o.on_case = [](std::size_t, const EvaluationCase&) { throw IoError("journal full"); };
  EXPECT_THROW(evaluate("cr16", model, o), IoError);
}

TEST(Evaluation, EvaluateRejectsBadInput) {
  const QuadraticPoseModel model = small_model();
  EvaluationOptions o;
  o.poses = 1;
  o.move.record_s = 1.0;
  EXPECT_THROW(evaluate("no-such-robot", model, o), InvalidArgument);
  EXPECT_THROW(evaluate("rig", model, o), InvalidArgument);  // one motor, not six
  o.payload_min_kg = 20;                                     // above the CR16's 16 kg
  o.payload_max_kg = 30;
  EXPECT_THROW(evaluate("cr16", model, o), InvalidArgument);
  o = {};
  o.move.accel_rate_hz = 10;
  EXPECT_THROW(evaluate("cr16", model, o), InvalidArgument);
}

TEST(Evaluation, ValuesPrintAsCode) {
  ShaperSummary s;
  s.shaper = "zvd";
  s.median_reduction = 0.5;
  s.p10_reduction = 0.25;
  s.median_delay_s = 0.1;
  s.median_settle_s = 0.2;
  s.unsettled = 3;
  EXPECT_EQ(s.to_string(), "settle::ShaperSummary{\"zvd\", 0.5, 0.25, 0.1, 0.2, 3u, 0, 0}");
  MoveMetrics m;
  m.peak_residual_mps2 = 1.5;
  m.trace_time_s = {0, 1};
  m.trace_mps2 = {2, 3};
  EXPECT_EQ(m.to_string(),
            "settle::MoveMetrics{\"none\", 1.5, 0, true, 0, 0, 0, 0, 0, {0, 1}, {2, 3}}");
  EXPECT_NE(MoveOptions{}.to_string().find("settle::Profile::scurve"), std::string::npos);
  EvaluationResult r;
  r.summary = {s};
  r.names = {"zvd"};
  EXPECT_EQ(r.to_string(), "settle::EvaluationResult{{}, {\"zvd\"}, {" + s.to_string() + "}, 0}");
}

}  // namespace settle
