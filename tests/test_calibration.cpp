// settle calibration: the planned grid, the twin run against the robot's modal truth, the
// log path against the twin path, failed stops, bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <set>

#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "test_support.hpp"

namespace settle {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

// Fast settings: a low accelerometer rate (the first modes are 7–15 Hz) and short rests.
CalibrationOptions fast_options() {
  CalibrationOptions o;
  o.payloads_kg = {8.0};
  o.accel_rate_hz = 2000.0;
  o.settle_s = 1.0;
  o.threads = 2;
  o.chunk_poses = 2;
  return o;
}

TEST(Calibration, PaperGridFixesAxes1And6AndStaysInLimitsAndBox) {
  const RobotDescription d = read_robot_description("cr16");
  const auto poses = plan_calibration_poses(d, CalibrationGrid::paper);
  // The paper measured 2328 poses per payload (sec. 4.2.2); ours is the same grid with our box.
  EXPECT_GT(poses.size(), 1800u);
  EXPECT_LT(poses.size(), 2800u);
  const Robot robot(d, default_payload(d, 0.0));
  const SafetyBox box;
  std::set<long> axis2;
  for (const auto& q : poses) {
    ASSERT_EQ(q.size(), 6u);
    EXPECT_EQ(q[0], d.home_rad[0]);
    EXPECT_EQ(q[5], d.home_rad[5]);
    EXPECT_NO_THROW(robot.check_pose(q));
    EXPECT_TRUE(box.contains(robot.flange_pose(q).position_m));
    axis2.insert(std::lround(q[1] / kDeg));
  }
  EXPECT_EQ(axis2.size(), 7u);
  EXPECT_EQ(*axis2.rbegin() - *axis2.begin(), 90);
  const auto coarse = plan_calibration_poses(d, CalibrationGrid::coarse);
  EXPECT_GE(coarse.size(), 80u);
  EXPECT_LE(coarse.size(), 200u);
}

// The CR16 with every joint linear at its catalog stiffness K₃: its free decays are exactly
// the linear modes, so the calibration pipeline (stops, excitation, identification, mode
// choice) can be held to the modal truth. With the catalog's three-segment law a decay's
// frequency and damping drift with its amplitude (docs/calibration.md). No drive friction or
// hysteresis either, whose energy loss the modal damping does not hold.
RobotDescription linear_cr16() {
  RobotDescription d = without_drive_effects(read_robot_description("cr16"));
  for (ElasticJointSpec& j : d.joints) {
    j.stiffness.law = StiffnessLaw::linear;
    j.stiffness.stiffness_nm_per_rad.fill(j.stiffness.stiffness_nm_per_rad[2]);
  }
  return d;
}

TEST(Calibration, TwinRunReproducesTheModalTruth) {
  const RobotDescription d = linear_cr16();
  const auto grid = plan_calibration_poses(d, CalibrationGrid::coarse);
  std::mt19937_64 rng(test::seed());
  std::vector<std::vector<double>> poses;
  const std::size_t first = std::uniform_int_distribution<std::size_t>(0, grid.size() - 4)(rng);
  poses.assign(grid.begin() + static_cast<std::ptrdiff_t>(first),
               grid.begin() + static_cast<std::ptrdiff_t>(first + 4));
  CalibrationOptions o = fast_options();
  const CalibrationReport r = run_calibration_on_twin(d, poses, o);
  ASSERT_EQ(r.dataset.samples.size(), poses.size());
  const Robot robot(d, default_payload(d, 8.0));
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const CalibrationSample& s = r.dataset.samples[i];
    ASSERT_EQ(s.status, SampleStatus::identified) << r.reasons[i];
    for (std::size_t j = 0; j < 6; ++j) EXPECT_NEAR(s.pose_rad[j], poses[i][j], 1e-12);
    EXPECT_EQ(s.payload_kg, 8.0);
    const ElasticMode truth = robot.modes(poses[i]).modes.front();
    EXPECT_NEAR(s.frequency_hz, truth.frequency_hz, 0.02 * truth.frequency_hz) << "pose " << i;
    EXPECT_NEAR(s.damping_ratio, truth.damping_ratio, 0.3 * truth.damping_ratio) << "pose " << i;
  }
}

TEST(Calibration, ExcitationStrokeAimsAtTheFirstModeInsideLimitsAndBox) {
  const RobotDescription d = read_robot_description("cr16");
  const Robot robot(d, default_payload(d, 8.0));
  const SafetyBox box;
  const auto grid = plan_calibration_poses(d, CalibrationGrid::coarse);
  std::size_t moved = 0;
  for (std::size_t i = 0; i < grid.size(); ++i) {
    const std::vector<double> pre = excitation_pose(robot, grid[i], i, 10.0, box);
    ASSERT_EQ(pre.size(), 6u);
    EXPECT_NO_THROW(robot.check_pose(pre));
    EXPECT_TRUE(box.contains(robot.flange_pose(pre).position_m));
    for (std::size_t j = 3; j < 6; ++j) EXPECT_EQ(pre[j], grid[i][j]);  // the wrist stays
    double largest = 0.0;
    for (std::size_t j = 0; j < 3; ++j) largest = std::max(largest, std::abs(pre[j] - grid[i][j]));
    if (largest == 0.0) continue;
    ++moved;
    EXPECT_LE(largest, 10.0 * kDeg + 1e-12);
    // The stroke is parallel to the motor components of M φ₁: it drives the first mode.
    const ModalAnalysis modal = robot.modes(grid[i]);
    const Eigen::VectorXd p =
        robot.mass_matrix(modal.rest.link_rad) *
        Eigen::Map<const Eigen::VectorXd>(modal.modes[0].joint_shape.data(), 6);
    Eigen::Vector3d stroke, aim;
    for (int j = 0; j < 3; ++j) {
      stroke(j) = pre[j] - grid[i][j];
      aim(j) = p(robot.motor_dofs()[j]);
    }
    EXPECT_NEAR(std::abs(stroke.normalized().dot(aim.normalized())), 1.0, 1e-9) << "pose " << i;
  }
  EXPECT_GT(moved, grid.size() * 9 / 10);
  // No stroke: the pose itself.
  EXPECT_EQ(excitation_pose(robot, grid[0], 0, 0.0, box), grid[0]);
}

TEST(Calibration, LogPathEqualsTwinPath) {
  const RobotDescription d = read_robot_description("cr16");
  const auto grid = plan_calibration_poses(d, CalibrationGrid::coarse);
  const std::vector<std::vector<double>> poses{grid[0], grid[1]};
  CalibrationOptions o = fast_options();
  o.threads = 1;
  const CalibrationDataset twin = calibrate_on_twin(d, poses, o);
  // The same run rebuilt by hand: start at the second pose, chunk 0's seed, through the CSV.
  const Robot robot(d, default_payload(d, 8.0));
  const JointCommand command = calibration_command(robot, poses[1], poses, o);
  const SimulationLog log =
      simulate(robot, calibration_twin_config(o, o.seed), command, o.settle_s);
  std::vector<std::string> columns{"time_s"};
  std::vector<std::vector<double>> data{log.time_s};
  for (std::size_t j = 0; j < 6; ++j) {
    columns.push_back(std::string("q") + std::to_string(j + 1) + "_cmd");
    data.push_back(log.command_rad[j]);
  }
  for (std::size_t j = 0; j < 6; ++j) {
    columns.push_back(std::string("q") + std::to_string(j + 1) + "_actual");
    data.push_back(log.encoder_rad[j]);
  }
  const char* const acc_names[] = {"acc_x", "acc_y", "acc_z"};
  for (std::size_t a = 0; a < 3; ++a) {
    columns.emplace_back(acc_names[a]);
    data.push_back(log.acc_mps2[a]);
  }
  const CsvTable table = parse_csv(format_csv(columns, data), "twin log");
  EXPECT_EQ(calibrate_from_log(table, 8.0), twin);
  EXPECT_EQ(twin.samples.size(), 2u);
}

// A run hands its chunks to on_chunk in run order at any thread count, and a run resumed
// from any whole number of them is the uninterrupted run, bit for bit.
TEST(Calibration, ChunksArriveInOrderAndAResumedRunIsTheUninterruptedOne) {
  const RobotDescription d = read_robot_description("cr16");
  const auto grid = plan_calibration_poses(d, CalibrationGrid::coarse);
  std::mt19937_64 rng(test::seed());
  const std::size_t first = std::uniform_int_distribution<std::size_t>(0, grid.size() - 3)(rng);
  const std::vector<std::vector<double>> poses(
      grid.begin() + static_cast<std::ptrdiff_t>(first),
      grid.begin() + static_cast<std::ptrdiff_t>(first + 3));
  CalibrationOptions o = fast_options();
  o.payloads_kg = {0.0, 16.0};
  o.chunk_poses = 2;  // chunks of 2 and 1 poses per payload
  o.settle_s = 0.5;
  const auto spans = calibration_chunks(poses.size(), o);
  ASSERT_EQ(spans.size(), 4u);
  EXPECT_EQ(spans[1], (CalibrationChunkSpan{0, 2, 3}));
  EXPECT_EQ(spans[2], (CalibrationChunkSpan{1, 0, 2}));
  std::vector<CalibrationChunkResult> chunks;
  o.on_chunk = [&](const CalibrationChunkResult& c) { chunks.push_back(c); };
  const CalibrationReport full = run_calibration_on_twin(d, poses, o);
  ASSERT_EQ(chunks.size(), spans.size());
  CalibrationReport joined;
  for (std::size_t c = 0; c < chunks.size(); ++c) {
    EXPECT_EQ(chunks[c].index, c);
    EXPECT_EQ(chunks[c].span, spans[c]);
    // The servo lag is fitted on each payload's first chunk and handed over with it.
    EXPECT_EQ(chunks[c].servo.has_value(), spans[c].begin == 0);
    joined.dataset.samples.insert(joined.dataset.samples.end(),
                                  chunks[c].part.dataset.samples.begin(),
                                  chunks[c].part.dataset.samples.end());
    joined.reasons.insert(joined.reasons.end(), chunks[c].part.reasons.begin(),
                          chunks[c].part.reasons.end());
  }
  EXPECT_EQ(joined.dataset.samples, full.dataset.samples);
  EXPECT_EQ(joined.reasons, full.reasons);
  ASSERT_TRUE(full.dataset.servo.has_value());

  // Interrupted after 1, 2 or 3 chunks and resumed, on another thread count.
  for (std::size_t done = 1; done < spans.size(); ++done) {
    CalibrationPartial partial;
    for (std::size_t c = 0; c < done; ++c) {
      const CalibrationReport& part = chunks[c].part;
      partial.report.dataset.samples.insert(partial.report.dataset.samples.end(),
                                            part.dataset.samples.begin(),
                                            part.dataset.samples.end());
      partial.report.reasons.insert(partial.report.reasons.end(), part.reasons.begin(),
                                    part.reasons.end());
      partial.servo.resize(spans[c].payload + 1);
      if (chunks[c].servo) partial.servo[spans[c].payload] = chunks[c].servo;
    }
    CalibrationOptions r = o;
    r.threads = done % 2 + 1;
    std::vector<std::size_t> seen;
    r.on_chunk = [&](const CalibrationChunkResult& c) { seen.push_back(c.index); };
    r.resume = partial;
    const CalibrationReport resumed = run_calibration_on_twin(d, poses, r);
    EXPECT_EQ(resumed, full) << "resumed after " << done << " chunks";
    ASSERT_EQ(seen.size(), spans.size() - done);
    EXPECT_EQ(seen.front(), done);
  }

  // A partial run that ends inside a chunk, or whose stops are not the plan's, is refused.
  CalibrationOptions bad = o;
  bad.resume = CalibrationPartial{};
  bad.resume->report.dataset.samples.assign(full.dataset.samples.begin(),
                                            full.dataset.samples.begin() + 1);
  bad.resume->report.reasons.assign(1, "");
  test::expect_throws_with<InvalidData>([&] { run_calibration_on_twin(d, poses, bad); },
                                        "not a whole number of chunks");
  bad.resume->report.dataset.samples.assign(full.dataset.samples.begin() + 2,
                                            full.dataset.samples.begin() + 4);
  bad.resume->report.reasons.assign(2, "");
  test::expect_throws_with<InvalidData>([&] { run_calibration_on_twin(d, poses, bad); },
                                        "is not the plan's stop");
}

// A synthetic log at `rate` of `samples` rows: a 0.2 s move of axis 2 to 0.1 rad, a rest to
// 1.2 s, a move back and a rest to the end; during the first rest acc_x, acc_y carry
// `rest_acc(t)` (in the direction 0.6, 0.8), all three axes noise of 1e-3 (acc_z about 9.8).
CsvTable two_stop_log(double rate, int samples, const std::function<double(double)>& rest_acc) {
  const std::vector<std::string> columns{"time_s", "q1", "q2",    "q3",    "q4",
                                         "q5",     "q6", "acc_x", "acc_y", "acc_z"};
  std::vector<std::vector<double>> data(columns.size());
  std::mt19937_64 rng(test::seed());
  std::normal_distribution<double> noise(0.0, 1e-3);
  for (int i = 0; i < samples; ++i) {
    const double t = i / rate;
    double q2 = 0.0, a = 0.0;
    if (t < 0.2) {
      q2 = 0.1 * t / 0.2;
    } else if (t < 1.2) {
      q2 = 0.1;
      a = rest_acc(t);
    } else if (t < 1.4) {
      q2 = 0.1 - 0.1 * (t - 1.2) / 0.2;
    }
    const double row[] = {
        t, 0, q2, 0, 0, 0, 0, 0.6 * a + noise(rng), 0.8 * a + noise(rng), 9.8 + noise(rng)};
    for (std::size_t c = 0; c < columns.size(); ++c) data[c].push_back(row[c]);
  }
  return parse_csv(format_csv(columns, data), "s");
}

// The decay after a stop at 0.2 s.
std::function<double(double)> decay(double f, double zeta) {
  return [f, zeta](double t) {
    const double w = 2 * std::numbers::pi * f, tau = t - 0.2;
    return std::exp(-zeta * w * tau) * std::cos(w * std::sqrt(1 - zeta * zeta) * tau);
  };
}

// Two stops; after the first a 10 Hz decay (ζ 0.02), after the second nothing moves. The
// first is identified at the synthetic truth; the second is kept, failed.
TEST(Calibration, FailedStopIsReportedNotDropped) {
  const double f = 10.0, zeta = 0.02;
  CsvTable log = two_stop_log(1000.0, 2600, decay(f, zeta));
  // The second stop's acc_z is exactly constant and x, y are pure noise: no decaying mode.
  for (std::size_t i = 1400; i < log.rows(); ++i) {
    log.data[log.index_of("acc_x")][i] = log.data[log.index_of("acc_y")][i] = 0.0;
    log.data[log.index_of("acc_z")][i] = 9.8;
  }
  const CalibrationReport r = calibration_report_from_log(log, 4.0);
  ASSERT_EQ(r.dataset.samples.size(), 2u);
  EXPECT_EQ(r.dataset.samples[0].status, SampleStatus::identified) << r.reasons[0];
  EXPECT_NEAR(r.dataset.samples[0].frequency_hz, f, 0.01);
  EXPECT_NEAR(r.dataset.samples[0].damping_ratio, zeta, 0.002);
  EXPECT_NEAR(r.dataset.samples[0].pose_rad[1], 0.1, 1e-12);
  EXPECT_EQ(r.dataset.samples[1].status, SampleStatus::failed);
  EXPECT_FALSE(r.reasons[1].empty());
  EXPECT_EQ(r.dataset.failed_count(), 1u);
  ASSERT_EQ(r.failure_counts().size(), 1u);
}

// A rest the arm does not keep: 0.25 s after the stop something moves it again (a stick-slip
// of the drives' friction), and what rings after that is not the stop's decay. The free decay
// identify finds covers a quarter of the rest, and the stop fails as disturbed-rest rather
// than giving the modes of a short stretch; the same record without the motion is identified.
TEST(Calibration, StopWhoseRestIsDisturbedFails) {
  const double f = 40.0;
  for (const bool disturbed : {false, true}) {
    const auto ring = decay(f, 0.02);
    const CalibrationReport r = calibration_report_from_log(
        two_stop_log(2000.0, 3000,
                     [&](double t) {
                       const bool slip = disturbed && t >= 0.45 && t < 0.55;
                       return ring(t) +
                              (slip ? 3.0 * std::sin(std::numbers::pi * (t - 0.45) / 0.1) : 0.0);
                     }),
        4.0);
    ASSERT_GE(r.dataset.samples.size(), 1u);
    if (disturbed) {
      EXPECT_EQ(r.dataset.samples[0].status, SampleStatus::failed);
      EXPECT_EQ(r.reasons[0].rfind("disturbed-rest: ", 0), 0u) << r.reasons[0];
    } else {
      EXPECT_EQ(r.dataset.samples[0].status, SampleStatus::identified) << r.reasons[0];
      EXPECT_NEAR(r.dataset.samples[0].frequency_hz, f, 0.05);
    }
  }
}

TEST(Calibration, BadInput) {
  EXPECT_THROW(parse_calibration_grid("fine"), InvalidArgument);
  const RobotDescription d = read_robot_description("cr16");
  const auto grid = plan_calibration_poses(d, CalibrationGrid::coarse);
  CalibrationOptions o = fast_options();
  o.payloads_kg = {20.0};
  EXPECT_THROW(calibrate_on_twin(d, {grid[0]}, o), InvalidArgument);
  o.payloads_kg = {-1.0};
  EXPECT_THROW(calibrate_on_twin(d, {grid[0]}, o), InvalidArgument);
  o = fast_options();
  EXPECT_THROW(calibrate_on_twin(d, {}, o), InvalidArgument);
  EXPECT_THROW(calibrate_on_twin(d, {{0, 0, 3.0, 0, 0, 0}}, o), InvalidArgument);  // J3 > 160°
  o.settle_s = 0.0;
  EXPECT_THROW(calibrate_on_twin(d, {grid[0]}, o), InvalidArgument);
  o = fast_options();
  for (double bad : {-1.0, 31.0, std::nan("")}) {
    o.excitation_deg = bad;
    EXPECT_THROW(calibrate_on_twin(d, {grid[0]}, o), InvalidArgument) << bad;
  }
  const CsvTable no_acc =
      parse_csv("time_s,q1,q2,q3,q4,q5,q6,acc_x,acc_y\n0,0,0,0,0,0,0,0,0\n", "t");
  EXPECT_THROW(calibrate_from_log(no_acc, 0.0), InvalidData);
  const CsvTable no_q6 =
      parse_csv("time_s,q1,q2,q3,q4,q5,acc_x,acc_y,acc_z\n0,0,0,0,0,0,0,0,0\n", "t");
  EXPECT_THROW(calibrate_from_log(no_q6, 0.0), InvalidData);
  const CsvTable ok =
      parse_csv("time_s,q1,q2,q3,q4,q5,q6,acc_x,acc_y,acc_z\n0,0,0,0,0,0,0,0,0,0\n", "t");
  EXPECT_THROW(calibrate_from_log(ok, -1.0), InvalidArgument);
}

}  // namespace
}  // namespace settle
