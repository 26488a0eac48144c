// settle::PhysicsPoseModel: recovery of the twin's parameters from a deliberately wrong start,
// held-out error against the twin's modal truth (Robot::modes of data/robots/cr16.json), mode
// association, identifiability, uncertainty, the model file, bad input.
//
// The data are the truth's lowest mode at calibration-grid poses with the identification's
// typical noise (0.3 % on f, 8 % on ζ, seeded); the fit starts from a description whose joint
// stiffnesses are off by ×0.6 … ×1.5, mass scale by ×1.3 and β by ×0.7, so recovering the truth
// is the fit's work, not the starting point's.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>

#include <unistd.h>

#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/physics_model.hpp"
#include "test_support.hpp"

namespace settle {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
// Per-joint factors of the wrong start (joint 1 … 6) and of its mass scale and β.
constexpr std::array<double, 6> kStiffnessOff{0.7, 1.4, 0.6, 1.3, 0.8, 1.5};
constexpr double kMassOff = 1.3;
constexpr double kBetaOff = 0.7;

JointPose to_pose(const std::vector<double>& q) {
  JointPose p{};
  std::copy(q.begin(), q.end(), p.begin());
  return p;
}

// Truth modes at a pose; mode index `k` (0 = first).
ElasticMode truth_mode(const Robot& robot, const JointPose& q, std::size_t k = 0) {
  return robot.modes(std::span<const double>(q.data(), q.size())).modes[k];
}

// Every second pose of the coarse grid at payloads 0, 8, 16 kg, the truth's first mode with
// 0.3 % / 8 % noise.
CalibrationDataset grid_dataset(const RobotDescription& truth, std::uint64_t seed,
                                std::size_t stride = 2) {
  const auto poses = plan_calibration_poses(truth, CalibrationGrid::coarse);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise;
  CalibrationDataset data;
  for (double m : {0.0, 8.0, 16.0}) {
    const Robot robot(truth, default_payload(truth, m));
    for (std::size_t i = 0; i < poses.size(); i += stride) {
      CalibrationSample s;
      s.pose_rad = to_pose(poses[i]);
      s.payload_kg = m;
      const ElasticMode mode = truth_mode(robot, s.pose_rad);
      s.frequency_hz = mode.frequency_hz * (1 + 0.003 * noise(rng));
      s.damping_ratio = mode.damping_ratio * (1 + 0.08 * noise(rng));
      s.frequency_std_hz = 0.003 * s.frequency_hz;
      s.damping_std = 0.08 * s.damping_ratio;
      s.quality = 0.99;
      data.samples.push_back(s);
    }
  }
  return data;
}

// cr16.json with the wrong parameters, written to a file of its own (the model file records
// where its nominal description is, so round trips need a real file).
std::filesystem::path write_wrong_description(const std::filesystem::path& dir,
                                              double extra_joint2 = 1.0) {
  std::ifstream in(data_dir() / "robots" / "cr16.json");
  nlohmann::json j = nlohmann::json::parse(in);
  j["name"] = "cr16_wrong";
  j["mjcf"] = (data_dir() / "robots" / "cr16.xml").string();
  for (std::size_t i = 0; i < 6; ++i) {
    for (auto& k : j["elastic_joints"][i]["stiffness_nm_per_rad"]) {
      k = k.get<double>() * kStiffnessOff[i] * (i == 1 ? extra_joint2 : 1.0);
    }
  }
  j["mass_scale"] = j["mass_scale"].get<double>() * kMassOff;
  j["damping_beta_s"] = j["damping_beta_s"].get<double>() * kBetaOff;
  std::filesystem::create_directories(dir);
  const auto path = dir / "cr16_wrong.json";
  std::ofstream(path) << j.dump(1);
  return path;
}

PhysicsFitOptions fast_options() {
  PhysicsFitOptions o;
  o.threads = 2;
  return o;
}

// One fit shared by the tests that only read it.
class PhysicsModel : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    truth_ = new RobotDescription(read_robot_description("cr16"));
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() /
                                     ("settle_physics_" + std::to_string(::getpid())));
    wrong_path_ = new std::string(write_wrong_description(*dir_).string());
    wrong_ = new RobotDescription(read_robot_description(*wrong_path_));
    data_ = new CalibrationDataset(grid_dataset(*truth_, 20261213));
    model_ = new PhysicsPoseModel(fit_physics(*data_, *wrong_, *wrong_path_, fast_options()));
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    std::filesystem::remove_all(*dir_, ec);
    delete model_;
    delete data_;
    delete wrong_;
    delete wrong_path_;
    delete dir_;
    delete truth_;
  }
  static inline RobotDescription* truth_ = nullptr;
  static inline RobotDescription* wrong_ = nullptr;
  static inline std::string* wrong_path_ = nullptr;
  static inline std::filesystem::path* dir_ = nullptr;
  static inline CalibrationDataset* data_ = nullptr;
  static inline PhysicsPoseModel* model_ = nullptr;
};

// The true value of a parameter of the wrong-start fit.
double true_value(const PhysicsParameter& p, const RobotDescription& truth) {
  switch (p.kind) {
    case PhysicsParameterKind::stiffness_scale:
      return 1.0 / kStiffnessOff[p.joint];
    case PhysicsParameterKind::mass_scale:
      return truth.mass_scale;
    case PhysicsParameterKind::damping_beta:
      return truth.damping_beta_s;
  }
  return 0.0;
}

TEST_F(PhysicsModel, RecoversTheTruthFromAWrongStart) {
  const PhysicsPoseModel& m = *model_;
  ASSERT_EQ(m.parameters.size(), 8u);  // six stiffness scales, mass scale, β
  EXPECT_EQ(m.training.samples, data_->samples.size());
  for (const PhysicsParameter& p : m.parameters) {
    SCOPED_TRACE(p.to_string());
    const double truth = true_value(p, *truth_);
    // The start was ≥ 20 % off for every parameter.
    EXPECT_GT(std::abs(std::log(p.nominal / truth)), std::log(1.2));
    if (!p.identifiable) continue;
    // Within 4 posterior std, and the std is a few percent at most: the data did the work.
    EXPECT_LT(std::abs(std::log(p.value / truth)), 4 * p.log_std + 1e-4);
    EXPECT_LT(p.log_std, 0.03);
  }
  // The residual spread is the noise put in (0.3 %, 8 %), not lack of fit.
  EXPECT_NEAR(m.frequency_log_std, 0.003, 0.0006);
  EXPECT_NEAR(m.damping_log_std, 0.08, 0.016);
  EXPECT_EQ(m.higher_mode_samples, 0u);
  EXPECT_NO_THROW(m.validate());
}

TEST_F(PhysicsModel, ReportsTheWristRollStiffnessAsUnidentifiable) {
  // The first mode hardly moves joint 6 (|shape| ≤ 0.04 at the grid poses), so its stiffness
  // is not seen; joints 1–5, the mass scale and β are.
  const auto names = model_->unidentifiable_parameters();
  ASSERT_EQ(names, std::vector<std::string>{"stiffness_scale.joint6"});
  const PhysicsParameter& j6 = model_->parameters[5];
  EXPECT_GT(j6.log_std, 0.5 * j6.prior_log_std);
  EXPECT_LT(std::abs(std::log(j6.value)), 0.2);  // held near its nominal by the prior
}

TEST_F(PhysicsModel, HeldOutFrequencyErrorIsFarBelowTwoPercentInsideAndBeyondTheGrid) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const QuadraticPoseModel quadratic = fit_quadratic(*data_);
  for (const double beyond_deg : {0.0, 20.0}) {
    SCOPED_TRACE("beyond the grid by " + std::to_string(beyond_deg) + " deg");
    std::vector<double> physics_error, quadratic_error;
    std::size_t covered = 0, extrapolated = 0;
    const int n = 60;
    for (int i = 0; i < n; ++i) {
      // The coarse grid: q2 0 … 90, q3 −30 … 90, q4 −30 … 60, q5 0 … 60 deg; q1, q6 free.
      auto pick = [&](double lo, double hi) {
        return (lo - beyond_deg + (hi - lo + 2 * beyond_deg) * u(rng)) * kDeg;
      };
      const JointPose q{
          (360 * u(rng) - 180) * kDeg, pick(0, 90), pick(-30, 90), pick(-30, 60), pick(0, 60),
          (360 * u(rng) - 180) * kDeg};
      const double payload = 16 * u(rng);
      const Robot robot(*truth_, default_payload(*truth_, payload));
      const double f = truth_mode(robot, q).frequency_hz;
      const ModePrediction p = model_->predict(q, payload);
      physics_error.push_back(std::abs(p.frequency_hz / f - 1));
      quadratic_error.push_back(std::abs(quadratic.predict(q, payload).frequency_hz / f - 1));
      covered += std::abs(p.frequency_hz - f) <= 2 * p.frequency_std_hz ? 1 : 0;
      extrapolated += p.extrapolated ? 1 : 0;
    }
    std::sort(physics_error.begin(), physics_error.end());
    std::sort(quadratic_error.begin(), quadratic_error.end());
    const double median = physics_error[n / 2];
    // Acceptance: ≤ 2 %; the model's structure is the truth's, so it does far better.
    EXPECT_LT(median, 0.005);
    EXPECT_LT(physics_error[n * 95 / 100], 0.02);
    // Consistency with an independent model on the same data: the physics model wins.
    EXPECT_LT(median, quadratic_error[n / 2]);
    // The std is that of a new measurement, so the truth lies inside 2 std nearly always.
    EXPECT_GE(covered, static_cast<std::size_t>(0.9 * n));
    if (beyond_deg > 0) {
      EXPECT_GT(extrapolated, static_cast<std::size_t>(n / 2));
    }
  }
}

TEST_F(PhysicsModel, PredictionIsTheFittedRobotsModalAnalysis) {
  // An independent path: Robot::modes of fitted_description() at the same pose and payload.
  const JointPose q{0.3, 40 * kDeg, 20 * kDeg, 10 * kDeg, 30 * kDeg, -0.5};
  const RobotDescription fitted = model_->fitted_description();
  const Robot robot(fitted, default_payload(fitted, 5.0));
  const auto modes = model_->predict_modes(q, 5.0, 3);
  ASSERT_EQ(modes.size(), 3u);
  for (std::size_t k = 0; k < 3; ++k) {
    const ElasticMode truth = truth_mode(robot, q, k);
    EXPECT_NEAR(modes[k].frequency_hz, truth.frequency_hz, 1e-12 * truth.frequency_hz);
    EXPECT_NEAR(modes[k].damping_ratio, truth.damping_ratio, 1e-12 * truth.damping_ratio);
    EXPECT_GT(modes[k].frequency_std_hz, 0.0);
    if (k > 0) {
      EXPECT_GT(modes[k].frequency_hz, modes[k - 1].frequency_hz);
    }
  }
  EXPECT_EQ(model_->predict(q, 5.0), modes.front());
  EXPECT_EQ(model_->predict_modes(q, 5.0, 50).size(), robot.dof());
  EXPECT_THROW((void)model_->predict_modes(q, 5.0, 0), InvalidArgument);
}

TEST_F(PhysicsModel, ExtrapolationIsFlaggedAndWidensTheStd) {
  const JointPose inside{0.0, 45 * kDeg, 30 * kDeg, 0.0, 30 * kDeg, 0.0};
  const ModePrediction a = model_->predict(inside, 8.0);
  EXPECT_FALSE(a.extrapolated);
  // Axis 1 and 6 never moved: by symmetry they have no effect and are not flagged.
  JointPose turned = inside;
  turned[0] = 2.0;
  turned[5] = -1.0;
  EXPECT_FALSE(model_->predict(turned, 8.0).extrapolated);
  // Axis 2 at 90 + 45°: d = 1 half-width (45°) beyond its training range [0°, 90°].
  JointPose out = inside;
  out[1] = 135 * kDeg;
  const ModePrediction b = model_->predict(out, 8.0);
  EXPECT_TRUE(b.extrapolated);
  // The residual part of the variance grows by (1 + d)² = 4.
  EXPECT_GE(b.frequency_std_hz / b.frequency_hz, 2.0 * model_->frequency_log_std * (1 - 1e-9));
  EXPECT_LT(a.frequency_std_hz / a.frequency_hz, 1.5 * model_->frequency_log_std);
}

TEST_F(PhysicsModel, ModelFileRoundTripsAndChecksItsRobot) {
  CrossValidationSummary cv;
  cv.folds = 5;
  cv.seed = 3;
  const std::string text = pose_model_to_json(*model_, cv);
  const PoseModelFile file = pose_model_from_json(text, "model.json");
  const auto* back = dynamic_cast<const PhysicsPoseModel*>(file.model.get());
  ASSERT_NE(back, nullptr);
  EXPECT_TRUE(*back == *model_);
  EXPECT_EQ(file.cross_validation, cv);
  const JointPose q{0.0, 30 * kDeg, 30 * kDeg, 0.0, 30 * kDeg, 0.0};
  EXPECT_EQ(back->predict(q, 4.0), model_->predict(q, 4.0));

  auto expect_invalid = [&](const std::string& doc, const std::string& words) {
    try {
      (void)pose_model_from_json(doc, "model.json");
      ADD_FAILURE() << "no error for " << words;
    } catch (const InvalidData& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  nlohmann::json j = nlohmann::json::parse(text);
  nlohmann::json v = j;
  v["version"] = 2;
  expect_invalid(v.dump(), "physics model version 2 is not supported");
  v = j;
  v["kind"] = "cubic";
  expect_invalid(v.dump(), "model kind 'cubic' is not supported (known: quadratic, physics)");
  v = j;
  v["physics"]["robot"]["source"] = (*dir_ / "missing.json").string();
  expect_invalid(v.dump(), "cannot be read");
  v = j;
  v["physics"]["robot"]["source"] = "cr16";  // the true robot: not the one fitted from
  expect_invalid(v.dump(), "is robot 'cr16', the model was fitted to 'cr16_wrong'");
  v = j;
  v["physics"]["robot"]["mjcf_fnv1a64"] = "0000000000000000";
  expect_invalid(v.dump(), "has changed since the model was fitted");
  v = j;
  v["physics"]["covariance"][0][1] = 1.0;
  expect_invalid(v.dump(), "covariance must be symmetric");
  // The description file edited after the fit: joint 2 stiffer.
  const auto edited = write_wrong_description(*dir_ / "edited", 1.1);
  v = j;
  v["physics"]["robot"]["source"] = edited.string();
  expect_invalid(v.dump(), "does not match the one the model was fitted from: joint joint2 K1");
}

TEST(PhysicsModelFit, AssociatesStopsThatIdentifiedTheSecondMode) {
  const RobotDescription truth = read_robot_description("cr16");
  CalibrationDataset data = grid_dataset(truth, test::seed(), 4);  // 75 stops
  // Every 7th stop identified the second mode instead of the first, at poses where the two are
  // distinct (the second ≥ 1.2× the first; where they nearly coincide either is plausible, and
  // the association is left to the fit's own judgement, not counted here).
  std::size_t swapped = 0;
  for (std::size_t i = 0; i < data.samples.size(); i += 7) {
    CalibrationSample& s = data.samples[i];
    const Robot robot(truth, default_payload(truth, s.payload_kg));
    const ElasticMode first = truth_mode(robot, s.pose_rad, 0);
    const ElasticMode second = truth_mode(robot, s.pose_rad, 1);
    if (second.frequency_hz < 1.2 * first.frequency_hz) continue;
    s.frequency_hz = second.frequency_hz * (1 + 0.003 * (static_cast<double>(i % 3) - 1.0));
    s.damping_ratio = second.damping_ratio;
    ++swapped;
  }
  ASSERT_GE(swapped, 8u);
  const auto dir = std::filesystem::temp_directory_path() /
                   ("settle_physics_assoc_" + std::to_string(::getpid()));
  const RobotDescription wrong = read_robot_description(write_wrong_description(dir).string());
  const PhysicsPoseModel m = fit_physics(data, wrong, "", fast_options());
  EXPECT_EQ(m.higher_mode_samples, swapped);
  EXPECT_EQ(m.outlier_samples, 0u);  // associated, none of them is an outlier
  EXPECT_NEAR(m.frequency_log_std, 0.003, 0.001);
  for (const PhysicsParameter& p : m.parameters) {
    if (p.identifiable) {
      // Within 5 % or, where the 75 noisy stops determine it less well, within 4 of its own
      // posterior stds: the fit's stated uncertainty must cover the truth.
      EXPECT_LT(std::abs(std::log(p.value / true_value(p, truth))), std::max(0.05, 4 * p.log_std))
          << p.name << " log_std " << p.log_std;
    }
  }
  // Without association the second-mode stops cannot be first modes: the fit leaves every one
  // of them out as an outlier (and only them: the spread of the rest is the association's).
  PhysicsFitOptions first_only = fast_options();
  first_only.associated_modes = 1;
  const PhysicsPoseModel naive = fit_physics(data, wrong, "", first_only);
  EXPECT_EQ(naive.higher_mode_samples, 0u);
  EXPECT_GE(naive.outlier_samples, swapped);
  EXPECT_LE(naive.outlier_samples, swapped + 2);
  EXPECT_NEAR(naive.frequency_log_std, m.frequency_log_std, 0.001);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
}

TEST(PhysicsModelFit, ResultDoesNotDependOnTheThreadCount) {
  const RobotDescription truth = read_robot_description("cr16");
  const CalibrationDataset data = grid_dataset(truth, 5, 5);  // 60 stops
  RobotDescription start = truth;
  for (double& k : start.joints[1].stiffness.stiffness_nm_per_rad) k *= 1.2;
  PhysicsFitOptions one = fast_options();
  one.fit_mass_scale = false;  // the mass-scale search is the same code path, and slow
  one.threads = 1;
  const PhysicsPoseModel a = fit_physics(data, start, "", one);
  PhysicsFitOptions two = one;
  two.threads = 2;
  const PhysicsPoseModel b = fit_physics(data, start, "", two);
  EXPECT_TRUE(a == b);
  EXPECT_EQ(a.parameters.size(), 7u);  // no mass scale
}

TEST(PhysicsModelFit, StartsBetaFromTheDataWhenTheDescriptionHasNone) {
  const RobotDescription truth = read_robot_description("cr16");
  const CalibrationDataset data = grid_dataset(truth, 9, 5);  // 60 stops
  RobotDescription start = truth;
  start.damping_beta_s = 0.0;
  PhysicsFitOptions o = fast_options();
  o.fit_mass_scale = false;
  const PhysicsPoseModel m = fit_physics(data, start, "", o);
  const PhysicsParameter& beta = m.parameters.back();
  ASSERT_EQ(beta.kind, PhysicsParameterKind::damping_beta);
  // The prior's centre is the least-squares β at the nominal stiffness, not 0.
  EXPECT_NEAR(beta.nominal / truth.damping_beta_s, 1.0, 0.05);
  EXPECT_NEAR(beta.value / truth.damping_beta_s, 1.0, 4 * beta.log_std);
  o.fit_damping = false;
  EXPECT_THROW((void)fit_physics(data, start, "", o), InvalidArgument);
}

TEST(PhysicsModelFit, BadInput) {
  const RobotDescription cr16 = read_robot_description("cr16");
  const CalibrationDataset data = grid_dataset(cr16, 1, 5);
  EXPECT_THROW((void)fit_physics(CalibrationDataset{}, cr16, "cr16"), NoResult);
  // 7 frequency parameters (six stiffness scales and the mass scale) need 8 stops.
  CalibrationDataset few;
  few.samples.assign(data.samples.begin(), data.samples.begin() + 7);
  try {
    (void)fit_physics(few, cr16, "cr16", fast_options());
    ADD_FAILURE() << "no error for 7 stops";
  } catch (const NoResult& e) {
    EXPECT_NE(std::string(e.what()).find("7 identified samples for 7 frequency parameters"),
              std::string::npos)
        << e.what();
  }
  CalibrationDataset bad = data;
  bad.samples[3].frequency_hz = std::nan("");
  EXPECT_THROW((void)fit_physics(bad, cr16, "cr16"), InvalidArgument);
  bad = data;
  bad.samples[2].pose_rad[2] = 170 * kDeg;  // J3's limits are ±160°
  try {
    (void)fit_physics(bad, cr16, "cr16", fast_options());
    ADD_FAILURE() << "no error for a pose outside the limits";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("sample 2 pose: J3 = 170 deg is outside its limits"),
              std::string::npos)
        << e.what();
  }
  bad = data;
  bad.samples[1].payload_kg = 20.0;
  EXPECT_THROW((void)fit_physics(bad, cr16, "cr16"), InvalidArgument);
  PhysicsFitOptions o;
  o.prior_log_std = 0.0;
  EXPECT_THROW((void)fit_physics(data, cr16, "cr16", o), InvalidArgument);
  o = {};
  o.associated_modes = 0;
  EXPECT_THROW((void)physics_fitter(cr16, "cr16", o), InvalidArgument);
  EXPECT_THROW((void)fit_physics(data, read_robot_description("rig"), "rig"), InvalidArgument);
}

TEST_F(PhysicsModel, PredictRejectsBadInput) {
  const JointPose q{0.0, 30 * kDeg, 30 * kDeg, 0.0, 30 * kDeg, 0.0};
  JointPose nan_pose = q;
  nan_pose[3] = std::nan("");
  EXPECT_THROW((void)model_->predict(nan_pose, 1.0), InvalidArgument);
  JointPose outside = q;
  outside[2] = 170 * kDeg;
  try {
    (void)model_->predict(outside, 1.0);
    ADD_FAILURE() << "no error for a pose outside the limits";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("physics pose model: pose: J3 = 170 deg"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW((void)model_->predict(q, -1.0), InvalidArgument);
  EXPECT_THROW((void)model_->predict(q, 16.5), InvalidArgument);
  EXPECT_THROW((void)model_->predict(q, std::nan("")), InvalidArgument);
  PhysicsPoseModel broken = *model_;
  broken.covariance.pop_back();
  EXPECT_THROW(broken.validate(), InvalidArgument);
  broken = *model_;
  broken.parameters[0].name = "stiffness_scale.joint9";
  EXPECT_THROW(broken.validate(), InvalidArgument);
  broken = *model_;
  broken.robot_source.clear();
  EXPECT_THROW((void)pose_model_to_json(broken, std::nullopt), InvalidArgument);
}

}  // namespace
}  // namespace settle
