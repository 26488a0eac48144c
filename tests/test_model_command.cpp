// The model command (model_command.hpp): the inversion of the elastic-joint model against the
// twin it inverts, its contract and bad input, and the whole pipeline on a generated arm.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "settle/evaluation.hpp"
#include "settle/model_command.hpp"
#include "settle/physics_model.hpp"
#include "settle/twin.hpp"
#include "test_support.hpp"

namespace settle {
namespace {

using test::deg;

// The CR16 without drive effects (its twin is then exactly the model the generator inverts).
RobotDescription cr16_plain() {
  RobotDescription d = read_robot_description("cr16");
  for (ElasticJointSpec& j : d.joints) j.drive = DriveEffects{};
  return d;
}

// Peak |a − a_rest| of a noise-free twin after `after_s`, the rest reading taken at the end.
double residual_after(const Robot& robot, const JointTrajectory& command, double after_s,
                      std::vector<double>* final_link = nullptr) {
  TwinConfig c;
  c.accelerometer.noise_density_mps2_per_sqrt_hz = 0;
  c.accelerometer.resolution_mps2 = 0;
  c.accelerometer.sample_rate_hz = 2000;
  const SimulationLog log = simulate(robot, c, command, 2.5);
  std::array<double, 3> rest{};
  for (std::size_t a = 0; a < 3; ++a) rest[a] = log.acc_mps2[a].back();
  double peak = 0.0;
  for (std::size_t i = 0; i < log.rows(); ++i) {
    if (log.time_s[i] < after_s || log.time_s[i] > log.time_s.back() - 0.5) continue;
    double m2 = 0;
    for (std::size_t a = 0; a < 3; ++a) m2 += std::pow(log.acc_mps2[a][i] - rest[a], 2);
    peak = std::max(peak, std::sqrt(m2));
  }
  if (final_link) *final_link = log.final_link_rad;
  return peak;
}

}  // namespace

TEST(ModelCommand, StopsTheExactModelDeadAndCompensatesTheSag) {
  // With the twin's own description as the model (no drive effects), the inversion must leave
  // under 1 % of the unshaped residual and bring the links to the target within 2 µrad; the
  // unshaped command leaves the gravity sag (mrad) and the full residual.
  const RobotDescription d = cr16_plain();
  const Robot robot(d, default_payload(d, 12.0));
  const JointTrajectory plan =
      plan_move(deg({0, 20, 40, 0, 30, 0}), deg({25, 50, 20, 20, 50, 15}), motion_limits(robot));
  ModelCommandOptions o;
  o.controller.servo_bandwidth_hz = TwinConfig{}.servo_bandwidth_hz;
  const ModelCommand mc = model_command(robot, plan, o);
  const double end = plan.end_time_s() + 2.0 / o.controller.command_rate_hz;
  std::vector<double> link_unshaped, link_model;
  const double unshaped =
      residual_after(robot, resample(plan, o.controller.command_rate_hz), end, &link_unshaped);
  const double shaped = residual_after(robot, mc.command, end + mc.delay_s, &link_model);
  EXPECT_LT(shaped, 0.01 * unshaped) << "unshaped " << unshaped << " m/s^2, model " << shaped;
  double sag = 0, error = 0;
  for (std::size_t j = 0; j < 6; ++j) {
    sag = std::max(sag, std::abs(link_unshaped[j] - plan.positions_rad[j].back()));
    error = std::max(error, std::abs(link_model[j] - plan.positions_rad[j].back()));
  }
  EXPECT_GT(sag, 5e-4);
  EXPECT_LT(error, 2e-6);
  // The first setpoint is where the arm is; the delay is the smoothing's.
  for (std::size_t j = 0; j < 6; ++j)
    EXPECT_EQ(mc.command.positions_rad[j].front(), plan.positions_rad[j].front());
  // The delay is the smoothing plus the damper filter's tail (to a nanoradian: ~15 β).
  EXPECT_GE(mc.delay_s, o.smoothing_s - 1e-9);
  EXPECT_LE(mc.delay_s, o.smoothing_s + 20 * d.damping_beta_s + 2.0 / o.controller.command_rate_hz);
}

TEST(ModelCommand, StreamRunsSegmentsInAControlLoop) {
  // Two moves queued one after the other and stepped into the twin once per period: the first
  // segment's setpoints are model_command()'s; the second continues from the compensated pose
  // without a jump; the links end at the second target.
  const RobotDescription d = cr16_plain();
  const Robot robot(d, default_payload(d, 8.0));
  const std::vector<double> a = deg({0, 20, 40, 0, 30, 0}), b = deg({20, 40, 30, 10, 40, 5}),
                            c = deg({-10, 30, 50, 0, 20, 0});
  const JointTrajectory first = plan_move(a, b, motion_limits(robot));
  JointTrajectory second = plan_move(b, c, motion_limits(robot));
  ModelCommandOptions o;
  o.controller.servo_bandwidth_hz = TwinConfig{}.servo_bandwidth_hz;
  ModelCommandStream stream(robot, o, a);
  stream.push(first);
  const std::size_t n_first = stream.pending();
  stream.push(second);
  const ModelCommand reference = model_command(robot, first, o);
  ASSERT_EQ(n_first, reference.command.samples());
  TwinConfig tc;
  tc.accelerometer.noise_density_mps2_per_sqrt_hz = 0;
  Twin twin(robot, tc, a);
  std::vector<double> sp(6), previous = a;
  double largest_step = 0;
  std::size_t k = 0;
  while (stream.step(sp)) {
    if (k < n_first) {
      for (std::size_t j = 0; j < 6; ++j)
        EXPECT_DOUBLE_EQ(sp[j], reference.command.positions_rad[j][k]);
    }
    for (std::size_t j = 0; j < 6; ++j)
      largest_step = std::max(largest_step, std::abs(sp[j] - previous[j]));
    previous = sp;
    ASSERT_EQ(twin.step(sp), StepStatus::ok);
    ++k;
  }
  // No jump at the switch: no step beyond the fastest joint's speed over a period (+10 %).
  EXPECT_LT(largest_step, 1.1 * 180.0 * std::numbers::pi / 180.0 / o.controller.command_rate_hz);
  for (int i = 0; i < 1500; ++i) twin.step(sp);
  for (std::size_t j = 0; j < 6; ++j) EXPECT_NEAR(twin.link_position_rad()[j], c[j], 1e-5);
  // Segments must join.
  EXPECT_THROW(stream.push(first), InvalidArgument);
}

TEST(ModelCommand, RefusesWhatItCannotDo) {
  const RobotDescription d = cr16_plain();
  const Robot robot(d, default_payload(d, 8.0));
  const JointTrajectory plan =
      plan_move(deg({0, 20, 40, 0, 30, 0}), deg({40, 60, 20, 0, 30, 0}), motion_limits(robot));
  // Wrong joint count.
  const JointTrajectory three =
      make_trajectory({"a", "b", "c"}, {0.0, 1.0}, {{0.0, 0.1}, {0.0, 0.1}, {0.0, 0.1}});
  EXPECT_THROW(model_command(robot, three, {}), InvalidArgument);
  // A limit the inverted motion exceeds: named with the joint and the limit.
  ModelCommandOptions slow;
  slow.limits = motion_limits(robot, 0.5);
  try {
    (void)model_command(robot, plan, slow);
    ADD_FAILURE() << "expected a limit error";
  } catch (const InvalidData& e) {
    EXPECT_NE(std::string(e.what()).find("rad/s, above its limit"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("joint J"), std::string::npos) << e.what();
  }
  // A motor whose peak torque the move needs more than: named with the joint and the peak.
  RobotDescription weak = d;
  weak.joints[1].drive.motor_peak_torque_nm = 50;
  const Robot weak_robot(weak, default_payload(weak, 8.0));
  try {
    (void)model_command(weak_robot, plan, {});
    ADD_FAILURE() << "expected a motor torque error";
  } catch (const InvalidData& e) {
    EXPECT_NE(std::string(e.what()).find("of motor torque"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("peak 50 N*m"), std::string::npos) << e.what();
  }
  // Bad options.
  ModelCommandOptions bad;
  bad.step_s = 0;
  EXPECT_THROW(model_command(robot, plan, bad), InvalidArgument);
  bad = {};
  bad.controller.servo_bandwidth_hz = -1;
  EXPECT_THROW(model_command(robot, plan, bad), InvalidArgument);
  // The rig's ruler has passive hinges: nothing to invert them with.
  const Robot rig = load_robot("rig", 0.0);
  const JointTrajectory swing = plan_move(deg({0}), deg({45}), motion_limits(rig));
  try {
    (void)model_command(rig, swing, {});
    ADD_FAILURE() << "expected the passive-hinge error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("passive"), std::string::npos) << e.what();
  }
}

namespace {

// A CR16-class arm unlike data/robots/cr16.json: link masses and centres of mass moved,
// stiffness segments and damping changed, written next to a modified copy of its MJCF.
std::filesystem::path generated_arm(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto factor = [&](double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(rng() >> 11) * 0x1.0p-53;
  };
  const std::filesystem::path src = data_dir() / "robots";
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("settle-arm-" + std::to_string(seed));
  std::filesystem::create_directories(dir);
  std::ifstream in(src / "cr16.xml");
  std::stringstream xml;
  xml << in.rdbuf();
  std::string text = xml.str();
  // Every <inertial pos="x y z" mass="m" …>: mass ×[0.8, 1.25], centre of mass ±2 cm.
  const std::regex inertial(R"re(<inertial pos="([^"]*)" mass="([^"]*)")re");
  std::string out;
  auto begin = std::sregex_iterator(text.begin(), text.end(), inertial);
  std::size_t last = 0;
  for (auto it = begin; it != std::sregex_iterator(); ++it) {
    out += text.substr(last, static_cast<std::size_t>(it->position()) - last);
    std::istringstream pos((*it)[1].str());
    double x = 0, y = 0, z = 0;
    pos >> x >> y >> z;
    std::ostringstream rep;
    rep.precision(10);
    rep << "<inertial pos=\"" << x + factor(-0.02, 0.02) << " " << y + factor(-0.02, 0.02) << " "
        << z + factor(-0.02, 0.02) << "\" mass=\"" << std::stod((*it)[2].str()) * factor(0.8, 1.25)
        << "\"";
    out += rep.str();
    last = static_cast<std::size_t>(it->position() + it->length());
  }
  out += text.substr(last);
  std::ofstream(dir / "arm.xml") << out;
  std::ifstream jin(src / "cr16.json");
  nlohmann::json j = nlohmann::json::parse(jin);
  j["name"] = "generated-arm";
  j["mjcf"] = "arm.xml";
  j["damping_beta_s"] = j["damping_beta_s"].get<double>() * factor(0.7, 1.4);
  for (auto& joint : j["elastic_joints"]) {
    const double f = factor(0.75, 1.3);
    auto& k = joint["stiffness_nm_per_rad"];
    k[0] = k[0].get<double>() * f;
    k[1] = k[1].get<double>() * f * factor(0.95, 1.05);
    k[2] = k[2].get<double>() * f;
    auto& t = joint["thresholds_nm"];
    t[0] = t[0].get<double>() * factor(0.8, 1.0);
    t[1] = t[1].get<double>() * factor(1.0, 1.2);
  }
  std::ofstream(dir / "arm.json") << j.dump(1);
  return dir / "arm.json";
}

}  // namespace

TEST(ModelCommand, FromAPhysicsModelAsTheCliGeneratesIt) {
  // A physics model fitted to the plain CR16's modal truth (every fourth pose of the coarse
  // grid at 0, 8 and 16 kg), and a move between two of its calibration poses.
  const RobotDescription d = cr16_plain();
  const auto poses = plan_calibration_poses(d, CalibrationGrid::coarse);
  CalibrationDataset data;
  for (double m : {0.0, 8.0, 16.0}) {
    const Robot truth(d, default_payload(d, m));
    for (std::size_t i = 0; i < poses.size(); i += 4) {
      CalibrationSample s;
      std::copy(poses[i].begin(), poses[i].end(), s.pose_rad.begin());
      s.payload_kg = m;
      const ElasticMode mode = truth.modes(poses[i]).modes[0];
      s.frequency_hz = mode.frequency_hz;
      s.damping_ratio = mode.damping_ratio;
      s.frequency_std_hz = 0.003 * s.frequency_hz;
      s.damping_std = 0.08 * s.damping_ratio;
      s.quality = 0.99;
      data.samples.push_back(s);
    }
  }
  PhysicsFitOptions fo;
  fo.threads = 2;
  const PhysicsPoseModel model = fit_physics(data, d, "cr16", fo);
  const RobotDescription fitted = model.fitted_description();
  const Robot robot(fitted, default_payload(fitted, 8.0));
  const JointTrajectory plan = plan_move(poses.front(), poses.back(), motion_limits(robot, 0.5));

  // The robot, controller and limits are the fitted model's; the setpoints are model_command()'s.
  PhysicsCommandOptions po;
  po.command_rate_hz = 250.0;
  po.servo_bandwidth_hz = 12.0;
  const PhysicsModelCommand run = model_command(model, plan, 8.0, po);
  EXPECT_EQ(run.options.controller, (ControllerModel{250.0, CommandInterpolation::linear, 12.0}));
  EXPECT_EQ(run.options.smoothing_s, po.smoothing_s);
  EXPECT_FALSE(run.options.shaper.has_value());
  ASSERT_EQ(run.options.limits.velocity_rad_s.size(), 6u);
  for (std::size_t j = 0; j < 6; ++j)
    EXPECT_EQ(run.options.limits.velocity_rad_s[j], robot.limits()[j].max_speed_rad_s);
  EXPECT_EQ(run.result, model_command(robot, plan, run.options));

  // The shaper on top: designed on the command grid for the two modes predicted at the end.
  po.shaper = ShaperKind::ei;
  po.vtol = 0.03;
  const PhysicsModelCommand top = model_command(model, plan, 8.0, po);
  ASSERT_TRUE(top.options.shaper.has_value());
  JointPose end{};
  for (std::size_t j = 0; j < 6; ++j) end[j] = plan.positions_rad[j].back();
  DesignRequest r;
  r.kind = ShaperKind::ei;
  r.vtol = 0.03;
  for (const ModePrediction& p : model.predict_modes(end, 8.0, 2)) r.modes.push_back(p.mode());
  r.sample_rate_hz = 250.0;
  EXPECT_EQ(*top.options.shaper, design(r));
  EXPECT_GT(top.result.delay_s, run.result.delay_s);
  EXPECT_EQ(po.to_string(),
            "settle::PhysicsCommandOptions{250, 12, 0.01, settle::ShaperKind::ei, 0.03, \"the "
            "plan\"}");
  EXPECT_EQ(top.to_string(), "settle::PhysicsModelCommand{" + top.result.to_string() + ", " +
                                 top.options.to_string() + "}");

  // What it refuses, with the CLI's messages.
  auto message = [&](double payload_kg, const JointTrajectory& p, const PhysicsCommandOptions& o) {
    try {
      (void)model_command(model, p, payload_kg, o);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  PhysicsCommandOptions named;
  named.plan_name = "move.csv";
  EXPECT_EQ(message(-1.0, plan, named), "--payload-kg -1 must be a finite mass >= 0 [kg]");
  EXPECT_EQ(message(20.0, plan, named),
            "--payload-kg 20 is outside the model's calibrated range [0, 16]");
  JointTrajectory beyond = plan;
  beyond.positions_rad[1].back() += 3.0;
  EXPECT_NE(message(8.0, beyond, named)
                .find("move.csv sample " + std::to_string(plan.samples()) + " joint J2 [rad] "),
            std::string::npos)
      << message(8.0, beyond, named);
  const JointTrajectory three =
      make_trajectory({"a", "b", "c"}, {0.0, 1.0}, {{0.0, 0.1}, {0.0, 0.1}, {0.0, 0.1}});
  EXPECT_EQ(message(8.0, three, named),
            "move.csv: the trajectory has 3 joints; the physics model's robot has 6");
  PhysicsCommandOptions vtol_alone;
  vtol_alone.vtol = 0.05;
  EXPECT_NE(message(8.0, plan, vtol_alone).find("give --shaper (ei, ei2, ei3 or si)"),
            std::string::npos);
  PhysicsCommandOptions vtol_zv = vtol_alone;
  vtol_zv.shaper = ShaperKind::zv;
  EXPECT_EQ(message(8.0, plan, vtol_zv),
            "--vtol applies to ei, ei2, ei3 and si; zv has no "
            "tolerance to set");
  EXPECT_THROW(vtol_zv.validate(), InvalidArgument);
  EXPECT_THROW(check_model_command_request(8.0, vtol_zv), InvalidArgument);
  EXPECT_THROW(check_model_command_request(std::nan(""), {}), InvalidArgument);
  EXPECT_NO_THROW(check_model_command_request(8.0, po));
  EXPECT_THROW((void)model_command(model, plan, 20.0), InvalidData);
  EXPECT_THROW((void)model_command(model, plan, -1.0), InvalidArgument);
}

TEST(ModelCommand, WholePipelineOnAnArmItWasNotDevelopedOn) {
  // Calibrate a generated arm on its twin (drive effects on), fit the physics model from a
  // wrong nominal (the original CR16 description: other masses, centres of mass, stiffness,
  // thresholds, damping), generate and evaluate: the model command must
  // reduce the residual by at least 75 % (median of the moves) and put the flange within
  // 0.25 mm of the target at rest (a fifth of the unshaped sag); the fit cannot move the
  // centres of mass, which sets the static error here.
  const std::uint64_t seed = test::seed();
  const std::filesystem::path arm = generated_arm(seed);
  const RobotDescription truth = read_robot_description(arm.string());
  // The nominal's drive figures are catalog-like, off from the twin's (as the demo's are).
  RobotDescription nominal = read_robot_description("cr16");
  for (ElasticJointSpec& j : nominal.joints) {
    j.drive.hysteresis_nm *= 0.8;
    j.drive.hysteresis_stiffness_nm_per_rad *= 1.25;
    j.drive.coulomb_nm *= 0.7;
    j.drive.viscous_nm_s_per_rad *= 1.3;
    j.drive.motor_peak_torque_nm = 0;
    j.drive.rotor_inertia_kgm2 = 0;
    j.drive.motor_max_speed_rad_s = 0;
  }
  CalibrationOptions co;
  co.payloads_kg = {0.0, 16.0};
  co.command_rate_hz = 500;
  co.accel_rate_hz = 4000;
  co.settle_s = 1.0;
  co.seed = seed;
  co.planning = nominal;
  std::vector<std::vector<double>> poses = plan_calibration_poses(nominal, CalibrationGrid::coarse);
  std::vector<std::vector<double>> subset;
  for (std::size_t i = 0; i < poses.size(); i += 5) subset.push_back(poses[i]);
  const CalibrationDataset data = calibrate_on_twin(truth, subset, co);
  ASSERT_GT(data.identified_count(), 40u);
  ASSERT_TRUE(data.servo.has_value());
  // Within 2 %: with the accelerometer rate a multiple of the command rate the setpoint
  // changes are seen up to one sample late (docs/commands.md, "Servo lag").
  EXPECT_NEAR(data.servo->bandwidth_hz, TwinConfig{}.servo_bandwidth_hz,
              0.02 * TwinConfig{}.servo_bandwidth_hz);
  PhysicsFitOptions fo;
  const PhysicsPoseModel model = fit_physics(data, nominal, "cr16", fo);
  EvaluationOptions eo;
  eo.poses = 6;
  eo.seed = seed;
  eo.move.record_s = 2.0;
  eo.move.keep_trace = false;
  const EvaluationResult r = evaluate(arm.string(), model, eo);
  double model_reduction = 0.0, model_flange = 1.0, unshaped_flange = 0.0;
  for (const ShaperSummary& s : r.summary) {
    if (s.shaper == "model") {
      model_reduction = s.median_reduction;
      model_flange = s.max_flange_error_m;
    } else if (s.shaper == "none") {
      unshaped_flange = s.median_flange_error_m;
    }
  }
  RecordProperty("model_reduction", std::to_string(model_reduction));
  RecordProperty("model_flange_m", std::to_string(model_flange));
  // Measured (6 moves) on seeds 1–5 and 20261213: 0.84, 0.90, 0.90, 0.93, 0.83, 0.95, the
  // flange within 0.08–0.19 mm; docs/commands.md has the study on the CR16.
  EXPECT_GE(model_reduction, 0.75) << "seed " << seed;
  EXPECT_LT(model_flange, 2.5e-4) << "seed " << seed;
  EXPECT_LT(model_flange, 0.2 * unshaped_flange) << "seed " << seed;
  std::filesystem::remove_all(arm.parent_path());
}

}  // namespace settle
