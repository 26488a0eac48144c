// settle demo: the paper's experiments on the twin, ours beside them, in one command.
// (a) the single-joint rig (Table 1), (b) the CR16 pose model (Table 3) and suppression at one
// pose (Table 4) and at the paper's ten poses (Table 5), (c) the random-pose evaluation.
// Prints the tables, writes DIR/report.html (inline SVG plots) and DIR/results.json.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "../../src/parallel.hpp"  // the worker pool settle's libraries use
#include "cli.hpp"
#include "demo_paper.hpp"
#include "evaluation_output.hpp"
#include "settle/calibration.hpp"
#include "settle/error.hpp"
#include "settle/evaluation.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/physics_model.hpp"
#include "settle/pose_model.hpp"
#include "settle/twin.hpp"
#include "svg_plot.hpp"

namespace settle::cli {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
struct DemoArgs {
  std::string out = "settle-demo";
  bool quick = false;
  std::size_t threads = 0;
};

std::vector<double> pose_of(const PaperPoint& p) {
  std::vector<double> q;
  for (double d : p.q_deg) q.push_back(d * kDeg);
  return q;
}

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Decimates a trace for plotting (every k-th point so at most ~1500 remain).
PlotSeries trace_series(const MoveMetrics& m, const std::string& label) {
  PlotSeries s;
  s.label = label;
  s.color = method_colour(label);
  const std::size_t k = std::max<std::size_t>(1, m.trace_time_s.size() / 1500);
  for (std::size_t i = 0; i < m.trace_time_s.size(); i += k) {
    s.x.push_back(m.trace_time_s[i]);
    s.y.push_back(m.trace_mps2[i]);
  }
  s.width = 1.2;
  return s;
}

Plot traces_plot(const std::string& title, const std::vector<MoveMetrics>& runs) {
  Plot p;
  p.title = title;
  p.x_label = "time after the unshaped command ends [s]";
  p.y_label = "|a - a_rest| [m/s^2]";
  for (const MoveMetrics& m : runs) p.series.push_back(trace_series(m, m.shaper));
  p.width_px = 1000;
  p.height_px = 340;
  // The residuals span decades (an unshaped ring-down against a model command at the noise).
  p.y_log = true;
  return p;
}

// A figure of the report: the plot and a one-sentence caption of what it shows.
std::string figure(const Plot& plot, const std::string& caption) {
  return "<figure>" + render_svg(plot) + "<figcaption>" + html_escape(caption) +
         "</figcaption></figure>\n";
}

Plot sensitivity_plot(const std::string& title, const std::vector<Shaper>& shapers,
                      const Mode& mode) {
  Plot p;
  p.title = title;
  p.x_label = "frequency / design frequency";
  p.y_label = "residual vibration V [%]";
  for (const Shaper& s : shapers) {
    PlotSeries ser;
    ser.label = s.name;
    ser.color = method_colour(s.name);
    for (int i = 0; i <= 300; ++i) {
      const double r = 0.5 + i / 300.0;
      ser.x.push_back(r);
      ser.y.push_back(100 * residual_vibration(s, Mode{r * mode.frequency_hz, mode.damping_ratio}));
    }
    p.series.push_back(ser);
  }
  p.y_min = 0;
  p.y_max = 100;
  return p;
}

std::string table_row(const std::vector<std::string>& cells) {
  std::string s = "<tr>";
  for (const auto& c : cells) s += "<td>" + html_escape(c) + "</td>";
  return s + "</tr>\n";
}
std::string table_head(const std::vector<std::string>& cells) {
  std::string s = "<tr>";
  for (const auto& c : cells) s += "<th>" + html_escape(c) + "</th>";
  return s + "</tr>\n";
}

// The physics model's starting point: cr16.json with its parameters deliberately off, as a
// vendor's or catalog's values are off from a real arm's (stiffness scales ×0.7 … ×1.5 per
// joint, link mass ×1.3, damping ×0.7), written to DIR/cr16-nominal.json so that
// `settle fit DIR/calibration.csv --model physics --robot DIR/cr16-nominal.json` reproduces the
// fit. Returns its path.
constexpr double kNominalStiffness[6] = {0.7, 1.4, 0.6, 1.3, 0.8, 1.5};
constexpr double kNominalMass = 1.3, kNominalDamping = 0.7;

std::filesystem::path write_nominal_description(const std::filesystem::path& dir) {
  const std::filesystem::path source = data_dir() / "robots" / "cr16.json";
  nlohmann::json j = nlohmann::json::parse(read_text_file(source));
  j["name"] = "cr16-nominal";
  j["title"] = "CR16 nominal description for the demo's physics fit (parameters off on purpose)";
  j["mjcf"] = (data_dir() / "robots" / j["mjcf"].get<std::string>()).string();
  j["mass_scale"] = j["mass_scale"].get<double>() * kNominalMass;
  j["damping_beta_s"] = j["damping_beta_s"].get<double>() * kNominalDamping;
  // A nominal description has catalog figures for the drives' hysteresis and friction, off
  // from the twin's as a catalog's are from one real gear (hysteresis torque ×0.8, its slope
  // ×1.25, Coulomb friction ×0.7, viscous ×1.3); the model command compensates with these. The
  // motor limits are the twin's alone.
  for (auto& joint : j["elastic_joints"]) {
    if (!joint.contains("drive")) continue;
    nlohmann::json& d = joint["drive"];
    for (const char* key : {"motor_peak_torque_nm", "rotor_inertia_kgm2", "motor_max_speed_deg_s"})
      d.erase(key);
    const std::pair<const char*, double> factors[] = {{"hysteresis_nm", 0.8},
                                                      {"hysteresis_stiffness_nm_per_rad", 1.25},
                                                      {"coulomb_nm", 0.7},
                                                      {"viscous_nm_s_per_rad", 1.3}};
    for (const auto& [key, factor] : factors) {
      if (d.contains(key)) d[key] = d[key].get<double>() * factor;
    }
  }
  for (std::size_t i = 0; i < j["elastic_joints"].size() && i < 6; ++i) {
    nlohmann::json& k = j["elastic_joints"][i]["stiffness_nm_per_rad"];
    if (k.is_array()) {
      for (auto& v : k) v = v.get<double>() * kNominalStiffness[i];
    } else {
      k = k.get<double>() * kNominalStiffness[i];
    }
  }
  j["notes"] =
      "Written by settle demo: data/robots/cr16.json with every joint's stiffness scaled "
      "by 0.7, 1.4, 0.6, 1.3, 0.8, 1.5, mass_scale x1.3, damping_beta_s x0.7, drive hysteresis "
      "torque x0.8 and slope x1.25, Coulomb friction x0.7, viscous x1.3, no motor limits.";
  const std::filesystem::path path = dir / "cr16-nominal.json";
  write_file_atomic(path, j.dump(2) + "\n");
  return path;
}
// What the demo prints and writes, gathered stage by stage: the text (printed as it comes),
// results.json and the report's HTML body.
struct DemoOutput {
  nlohmann::ordered_json results;
  std::string html, text;
  void say(const std::string& s) {
    std::cout << s << std::flush;
    text += s;
  }
};

// (a) The single-joint rig: the mode identified from an unshaped run, the move sized to the
// paper's unshaped residual, Table 1.
void run_rig(const DemoArgs& args, DemoOutput& out) {
  char line[512];
  out.say("== (a) single-joint rig: 45 deg move, mode identified from the unshaped run ==\n");
  const Robot rig = load_robot("rig", 0.0);
  MoveOptions rig_o;
  rig_o.record_s = args.quick ? 3.0 : 6.0;
  rig_o.seed = 11;
  const MoveSpec rig_move{{0.0}, {45 * kDeg}, 0.0};
  // Identify from the unshaped run's accelerometer, as on the real rig.
  const JointTrajectory rig_cmd = resample(
      plan_move(rig_move.from_rad, rig_move.to_rad, motion_limits(rig)), rig_o.command_rate_hz);
  TwinConfig rig_cfg;
  rig_cfg.command_rate_hz = rig_o.command_rate_hz;
  rig_cfg.accelerometer.sample_rate_hz = rig_o.accel_rate_hz;
  rig_cfg.seed = rig_o.seed;
  const SimulationLog rig_log =
      simulate(rig, rig_cfg, JointCommand{rig_cmd.time_s, rig_cmd.positions_rad}, rig_o.record_s);
  IdentifyOptions io;
  io.start_s = rig_cmd.end_time_s() + 1.0 / rig_o.command_rate_hz;
  io.modes = 1;
  const std::vector<std::vector<double>> rig_axes(rig_log.acc_mps2.begin(), rig_log.acc_mps2.end());
  const IdentifyResult rig_id = identify_principal(rig_log.time_s, rig_axes, io);
  if (!rig_id.ok()) throw NoResult("rig identification failed: " + rig_id.message);
  const Mode rig_mode = rig_id.modes.front().mode();
  const Mode rig_truth = rig.modes(rig_move.to_rad).modes.front().to_mode();
  std::snprintf(line, sizeof line,
                "identified f = %.4f Hz (omega %.3f rad/s), zeta = %.5f; modal truth %.4f Hz, "
                "%.5f; paper 17.872 rad/s, 0.0089\n",
                rig_mode.frequency_hz, rig_mode.omega_rad_s(), rig_mode.damping_ratio,
                rig_truth.frequency_hz, rig_truth.damping_ratio);
  out.say(line);
  std::vector<Shaper> rig_shapers;
  for (ShaperKind k : {ShaperKind::zv, ShaperKind::zvd, ShaperKind::ei}) {
    DesignRequest r;
    r.kind = k;
    r.modes = {rig_mode};
    r.sample_rate_hz = rig_o.command_rate_hz;
    rig_shapers.push_back(design(r));
  }
  // The move sized like for like: the 45 deg move at full speed leaves tens of m/s² unshaped,
  // the paper's rig 1.263, so the speed fraction (velocity, acceleration and jerk limits
  // together) is bisected until the unshaped residual is the paper's.
  double rig_fraction = 1.0;
  {
    auto unshaped_peak = [&](double f) {
      MoveOptions o = rig_o;
      o.limits = motion_limits(rig, f);
      return compare_shapers(rig, rig_move, {}, o).front().peak_residual_mps2;
    };
    double lo = 1e-3, hi = 1.0;
    if (unshaped_peak(hi) > kPaperRigPeak && unshaped_peak(lo) < kPaperRigPeak) {
      for (int it = 0; it < 30 && hi / lo > 1.0005; ++it) {
        const double mid = std::sqrt(lo * hi);
        (unshaped_peak(mid) > kPaperRigPeak ? hi : lo) = mid;
      }
      rig_fraction = std::sqrt(lo * hi);
    }
    rig_o.limits = motion_limits(rig, rig_fraction);
  }
  std::snprintf(line, sizeof line,
                "move sized to the paper's unshaped residual (%.3f m/s^2): speed fraction %.4f "
                "(%.2f deg/s)\n",
                kPaperRigPeak, rig_fraction, rig_o.limits.velocity_rad_s.front() / kDeg);
  out.say(line);
  const std::vector<MoveMetrics> rig_runs = compare_shapers(rig, rig_move, rig_shapers, rig_o);
  out.say(
      "Table 1   peak [m/s^2]  reduction  below 10 % [s]  | paper: peak  reduction  below 10 %\n");
  nlohmann::ordered_json t1 = nlohmann::ordered_json::array();
  std::string t1h = table_head({"shaper", "peak [m/s²]", "reduction", "below 10 % [s]",
                                "paper peak", "paper reduction", "paper below 10 % [s]"});
  for (std::size_t s = 0; s < rig_runs.size(); ++s) {
    const MoveMetrics& m = rig_runs[s];
    const double red = 100 * reduction(rig_runs[0], m);
    const std::string pr = s ? fmt("%.1f %%", kPaperRig[s - 1]) : "/";
    const std::string pt = s ? fmt("%.3f", kPaperRigTime[s - 1]) : "/";
    const std::string pp =
        s ? fmt("%.3f", kPaperRigPeak * (1 - kPaperRig[s - 1] / 100)) : fmt("%.3f", kPaperRigPeak);
    std::snprintf(line, sizeof line, "%-6s    %10.3f  %8.1f %%  %14.3f  |        %s  %9s  %10s\n",
                  m.shaper.c_str(), m.peak_residual_mps2, red, m.settle_time_s, pp.c_str(),
                  pr.c_str(), pt.c_str());
    out.say(line);
    t1.push_back({{"shaper", m.shaper},
                  {"peak_mps2", m.peak_residual_mps2},
                  {"reduction", red / 100},
                  {"settle_s", m.settle_time_s},
                  {"settled", m.settled}});
    t1h += table_row({m.shaper, fmt("%.3f", m.peak_residual_mps2), s ? fmt("%.1f %%", red) : "/",
                      fmt("%.3f", m.settle_time_s), pp, pr, pt});
  }
  out.results["rig"] = {
      {"identified",
       {{"frequency_hz", rig_mode.frequency_hz}, {"damping_ratio", rig_mode.damping_ratio}}},
      {"truth",
       {{"frequency_hz", rig_truth.frequency_hz}, {"damping_ratio", rig_truth.damping_ratio}}},
      {"speed_fraction", rig_fraction},
      {"table1", t1}};
  out.html +=
      "<h2>(a) Single-joint rig — Table 1</h2>\n<p>45° move at 500 Hz, its speed sized so "
      "that the unshaped residual is the paper's " +
      fmt("%.3f m/s²", kPaperRigPeak) + " (speed fraction " + fmt("%.4f", rig_fraction) +
      "); mode identified from a full-speed unshaped run's accelerometer: " +
      fmt("%.4f Hz", rig_mode.frequency_hz) + ", ζ = " + fmt("%.5f", rig_mode.damping_ratio) +
      " (modal truth " + fmt("%.4f Hz", rig_truth.frequency_hz) +
      ", ζ = " + fmt("%.5f", rig_truth.damping_ratio) + "; paper 2.844 Hz, 0.0089).</p>\n<table>" +
      t1h + "</table>\n" +
      figure(traces_plot("Rig: residual acceleration", rig_runs),
             "The rig's residual acceleration after the move, unshaped and with each shaper, "
             "on a logarithmic axis (each grid line a factor of 10).") +
      figure(
          sensitivity_plot("Rig shapers: sensitivity at ζ = " + fmt("%.4f", rig_mode.damping_ratio),
                           rig_shapers, rig_mode),
          "Residual vibration left by each rig shaper when the real mode is off the one it was "
          "designed for: how wrong the identified frequency may be before a shaper stops "
          "working.");
}

// The CR16's calibration on the twin and the two pose models fitted to it.
struct CrModels {
  RobotDescription cr;  // the twin's description: used only to score
  std::filesystem::path nominal_path;
  RobotDescription nominal;  // the deliberately wrong one the fit starts from
  CalibrationDataset ds;
  QuadraticPoseModel model;
  CrossValidationResult cv;
  PhysicsPoseModel physics;
  std::optional<CrossValidationSummary> pcv;
  std::string params_h;  // the physics parameters' HTML table rows
};

// (b) Calibration on the coarse grid, the quadratic model and the physics model, written to
// DIR; the fitted physics parameters beside the twin's.
CrModels calibrate_and_fit(const DemoArgs& args, std::size_t threads, DemoOutput& out) {
  char line[512];
  out.say("\n== (b) CR16: calibration on the twin (coarse grid), quadratic pose model ==\n");
  const RobotDescription cr = read_robot_description("cr16");
  // The nominal description a user of the arm would have: deliberately wrong. It plans the
  // calibration (the excitation strokes' aim, the limits), and the physics model starts from it.
  const std::filesystem::path nominal_path =
      std::filesystem::absolute(write_nominal_description(args.out));
  const RobotDescription nominal = read_robot_description(nominal_path.string());
  CalibrationOptions co;
  co.planning = nominal;
  co.grid = CalibrationGrid::coarse;
  co.payloads_kg = args.quick ? std::vector<double>{0, 16} : std::vector<double>{0, 8, 16};
  co.threads = static_cast<unsigned>(threads);
  co.progress = stderr_progress("calibrate", "stops");
  const auto tc0 = std::chrono::steady_clock::now();
  const CalibrationReport cal =
      run_calibration_on_twin(cr, plan_calibration_poses(nominal, co.grid, co.box), co);
  const double cal_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - tc0).count();
  const CalibrationDataset& ds = cal.dataset;
  write_file_atomic(std::filesystem::path(args.out) / "calibration.csv",
                    format_calibration_dataset(ds));
  const QuadraticPoseModel model = fit_quadratic(ds);
  const CrossValidationResult cv = cross_validate(ds, quadratic_fitter());
  write_pose_model(std::filesystem::path(args.out) / "model.json", model, cv.summary);
  std::snprintf(line, sizeof line,
                "calibration: %zu stops (%zu identified) at payloads %s kg in %.1f s -> "
                "%s/calibration.csv\nquadratic model (log targets, rank %zu of 36): 5-fold CV "
                "frequency error median %.2f %%, P95 %.2f %% -> %s/model.json\n",
                ds.samples.size(), ds.identified_count(), args.quick ? "0,16" : "0,8,16", cal_s,
                args.out.c_str(), model.rank(), 100 * cv.summary.errors.frequency.median,
                100 * cv.summary.errors.frequency.p95, args.out.c_str());
  out.say(line);
  out.results["calibration"] = {{"grid", "coarse"},
                                {"stops", ds.samples.size()},
                                {"identified", ds.identified_count()},
                                {"seconds", cal_s},
                                {"cv_frequency_median", cv.summary.errors.frequency.median},
                                {"cv_frequency_p95", cv.summary.errors.frequency.p95},
                                {"cv_damping_median", cv.summary.errors.damping.median}};
  // The physics model, from the nominal description.
  PhysicsFitOptions po;
  po.threads = static_cast<unsigned>(threads);
  const auto tp0 = std::chrono::steady_clock::now();
  const PhysicsPoseModel physics = fit_physics(ds, nominal, nominal_path.string(), po);
  const double fit_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - tp0).count();
  std::optional<CrossValidationSummary> pcv;
  if (!args.quick)
    pcv = cross_validate(ds, physics_fitter(nominal, nominal_path.string(), po)).summary;
  write_pose_model(std::filesystem::path(args.out) / "physics.json", physics, pcv);
  std::snprintf(
      line, sizeof line,
      "physics model from %s (stiffness x0.7..x1.5, mass x1.3, damping x0.7 off the "
      "twin) fitted in %.1f s; %zu stops matched to a higher mode; residual spread "
      "%.2f %% in f%s -> %s/physics.json\n",
      nominal_path.filename().c_str(), fit_s, physics.higher_mode_samples,
      100 * physics.frequency_log_std,
      pcv ? fmt("; 5-fold CV frequency error median %.2f %%", 100 * pcv->errors.frequency.median)
                .c_str()
          : "",
      args.out.c_str());
  out.say(line);
  out.say("  parameter                 nominal    fitted   twin's value\n");
  nlohmann::ordered_json params = nlohmann::ordered_json::array();
  std::string params_h = table_head(
      {"parameter", "nominal (start)", "fitted", "± (relative)", "twin's value", "identifiable"});
  for (const PhysicsParameter& pp : physics.parameters) {
    // The twin's value of the same parameter, relative to the nominal description.
    double truth = 1.0;
    if (pp.kind == PhysicsParameterKind::stiffness_scale) truth = 1.0 / kNominalStiffness[pp.joint];
    if (pp.kind == PhysicsParameterKind::mass_scale) truth = cr.mass_scale;
    if (pp.kind == PhysicsParameterKind::damping_beta) truth = cr.damping_beta_s;
    std::snprintf(line, sizeof line, "  %-24s %9.4g %9.4g  %9.4g%s\n", pp.name.c_str(), pp.nominal,
                  pp.value, truth,
                  pp.identifiable ? "" : "   (not identifiable: held by the prior)");
    out.say(line);
    params.push_back({{"name", pp.name},
                      {"nominal", pp.nominal},
                      {"fitted", pp.value},
                      {"log_std", pp.log_std},
                      {"twin", truth},
                      {"identifiable", pp.identifiable}});
    params_h += table_row({pp.name, fmt("%.4g", pp.nominal), fmt("%.4g", pp.value),
                           fmt("%.1f %%", 100 * pp.log_std), fmt("%.4g", truth),
                           pp.identifiable ? "yes" : "no (prior)"});
  }
  out.results["physics"] = {{"nominal", nominal_path.string()},
                            {"fit_seconds", fit_s},
                            {"higher_mode_samples", physics.higher_mode_samples},
                            {"frequency_log_std", physics.frequency_log_std},
                            {"parameters", params}};
  if (pcv) {
    out.results["physics"]["cv_frequency_median"] = pcv->errors.frequency.median;
    out.results["physics"]["cv_frequency_p95"] = pcv->errors.frequency.p95;
  }
  return CrModels{cr, nominal_path, nominal, ds, model, cv, physics, pcv, params_h};
}

// Both models' predictions at the paper's ten points against the twin's modal truth.
struct PaperPredictions {
  std::vector<ModePrediction> preds, ppreds;  // quadratic, physics
  std::vector<Mode> truths;
  std::string t3h;  // Table 3's HTML rows
};

// Table 3.
PaperPredictions table3(const CrModels& m, DemoOutput& out) {
  const RobotDescription& cr = m.cr;
  const QuadraticPoseModel& model = m.model;
  const PhysicsPoseModel& physics = m.physics;
  char line[512];
  out.say(
      "Table 3   pose q2..q5 [deg]  m   w_pred  w_true  err%  | paper err%   z_pred   z_true   "
      "err%  | paper err%  | physics w  err%\n");
  nlohmann::ordered_json t3 = nlohmann::ordered_json::array();
  std::string t3h =
      table_head({"θ2..θ5 [°]", "m [kg]", "ω̂ quadratic [rad/s]", "ω twin [rad/s]", "Δω", "paper Δω",
                  "ζ̂", "ζ twin", "Δζ", "paper Δζ", "ω̂ physics [rad/s]", "Δω physics"});
  std::vector<ModePrediction> preds, ppreds;
  std::vector<Mode> truths;
  for (const PaperPoint& p : kPaperPoints) {
    const Robot robot(cr, default_payload(cr, p.payload_kg));
    const std::vector<double> q = pose_of(p);
    JointPose jp{};
    std::copy(q.begin(), q.end(), jp.begin());
    const ModePrediction pr = model.predict(jp, p.payload_kg);
    const ModePrediction pp = physics.predict(jp, p.payload_kg);
    const Mode tr = robot.modes(q).modes.front().to_mode();
    preds.push_back(pr);
    ppreds.push_back(pp);
    truths.push_back(tr);
    const double ew = 100 * std::abs(pr.frequency_hz - tr.frequency_hz) / tr.frequency_hz;
    const double epw = 100 * std::abs(pp.frequency_hz - tr.frequency_hz) / tr.frequency_hz;
    const double ez = 100 * std::abs(pr.damping_ratio - tr.damping_ratio) / tr.damping_ratio;
    const std::string pose = fmt("%g", p.q_deg[1]) + "/" + fmt("%g", p.q_deg[2]) + "/" +
                             fmt("%g", p.q_deg[3]) + "/" + fmt("%g", p.q_deg[4]);
    std::snprintf(line, sizeof line,
                  "          %-16s %4.0f  %6.2f  %6.2f  %5.2f |   %6.2f    %.5f  %.5f  %5.2f  "
                  "|   %5.2f  |   %6.2f  %5.2f\n",
                  pose.c_str(), p.payload_kg, pr.mode().omega_rad_s(), tr.omega_rad_s(), ew,
                  p.omega_err_pct, pr.damping_ratio, tr.damping_ratio, ez, p.zeta_err_pct,
                  pp.mode().omega_rad_s(), epw);
    out.say(line);
    t3.push_back({{"pose_deg", p.q_deg},
                  {"payload_kg", p.payload_kg},
                  {"omega_pred_rad_s", pr.mode().omega_rad_s()},
                  {"omega_true_rad_s", tr.omega_rad_s()},
                  {"omega_error", ew / 100},
                  {"paper_omega_error", p.omega_err_pct / 100},
                  {"zeta_pred", pr.damping_ratio},
                  {"zeta_true", tr.damping_ratio},
                  {"zeta_error", ez / 100},
                  {"paper_zeta_error", p.zeta_err_pct / 100},
                  {"omega_physics_rad_s", pp.mode().omega_rad_s()},
                  {"omega_physics_error", epw / 100}});
    t3h += table_row({pose, fmt("%g", p.payload_kg), fmt("%.2f", pr.mode().omega_rad_s()),
                      fmt("%.2f", tr.omega_rad_s()), fmt("%.2f %%", ew),
                      fmt("%.2f %%", p.omega_err_pct), fmt("%.5f", pr.damping_ratio),
                      fmt("%.5f", tr.damping_ratio), fmt("%.2f %%", ez),
                      fmt("%.2f %%", p.zeta_err_pct), fmt("%.2f", pp.mode().omega_rad_s()),
                      fmt("%.2f %%", epw)});
  }
  out.results["table3"] = t3;
  return PaperPredictions{preds, ppreds, truths, t3h};
}

// The runs at the paper's points: per point, unshaped, the paper's three shapers from the
// quadratic model, three two-mode shapers from the physics model and the model commands.
struct PaperPointRuns {
  std::vector<std::vector<MoveMetrics>> runs;
  std::vector<std::vector<Shaper>> shapers;
};

PaperPointRuns run_paper_points(const DemoArgs& args, const CrModels& m,
                                const PaperPredictions& pred, std::size_t threads) {
  const RobotDescription& cr = m.cr;
  const PhysicsPoseModel& physics = m.physics;
  const std::vector<ModePrediction>& preds = pred.preds;
  // Table 4 and 5: a 30°/30° J2/J3 move ending at each paper point, shapers from the model.
  MoveOptions cr_o;
  cr_o.record_s = args.quick ? 1.5 : 4.0;
  cr_o.seed = 21;
  auto move_to = [](const std::vector<double>& target, double payload) {
    std::vector<double> from = target;
    from[1] -= 30 * kDeg;
    from[2] -= 30 * kDeg;
    return MoveSpec{from, target, payload};
  };
  std::vector<std::vector<MoveMetrics>> t5runs(std::size(kPaperPoints));
  std::vector<std::vector<Shaper>> t5shapers(std::size(kPaperPoints));
  // One paper point per task on the pool; each point's results go to its own slot.
  detail::parallel_for(std::size(kPaperPoints), static_cast<unsigned>(threads), [&](std::size_t i) {
    const PaperPoint& p = kPaperPoints[i];
    const Robot robot(cr, default_payload(cr, p.payload_kg));
    std::vector<Shaper> s = evaluation_shapers({&preds[i], 1}, cr_o.command_rate_hz);
    s.resize(3);  // the paper's three: ZV, ZVD, EI, from the quadratic model
    // Ours: the physics model's two lowest modes, ZVD, EI and EI2 of both.
    JointPose jp{};
    const std::vector<double> q = pose_of(p);
    std::copy(q.begin(), q.end(), jp.begin());
    const std::vector<Shaper> two =
        evaluation_shapers(physics.predict_modes(jp, p.payload_kg, 2), cr_o.command_rate_hz);
    s.insert(s.end(), two.begin() + 1, two.begin() + 4);
    MoveOptions o = cr_o;
    o.seed += i;
    const MoveSpec mv = move_to(pose_of(p), p.payload_kg);
    t5runs[i] = compare_shapers(robot, mv, s, o);
    t5shapers[i] = s;
    // The model commands from the physics model (docs/commands.md).
    const std::vector<ModePrediction> modes = physics.predict_modes(jp, p.payload_kg, 2);
    for (const CommandMethod& method : default_command_methods()) {
      t5runs[i].push_back(run_command_method(robot, physics, mv, method, modes, o,
                                             t5runs[i].front().threshold_mps2, p.payload_kg));
    }
  });
  return PaperPointRuns{t5runs, t5shapers};
}

// Table 4: the paper's point 2 (θ2 = 30°, 8 kg), where its model was most accurate.
constexpr std::size_t kTable4Point = 1;

// Table 4; returns its HTML rows.
std::string table4(const PaperPointRuns& runs, DemoOutput& out) {
  const std::vector<MoveMetrics>& t4 = runs.runs[kTable4Point];
  char line[512];
  out.say(
      "\nTable 4 (q = 0/30/0/0/0/0 deg, 8 kg)  peak [g]  reduction  below 10 % [s]  | paper: "
      "peak [g]  reduction  below 10 %\n");
  nlohmann::ordered_json t4j = nlohmann::ordered_json::array();
  std::string t4h = table_head({"shaper", "peak [g]", "reduction", "below 10 % [s]",
                                "paper peak [g]", "paper reduction", "paper below 10 % [s]"});
  for (std::size_t s = 0; s < t4.size(); ++s) {
    const MoveMetrics& m = t4[s];
    const double red = 100 * reduction(t4[0], m);
    // Rows 1–3: the paper's method (quadratic model, first mode) beside the paper's numbers;
    // rows 4–6: ours (physics model, two modes), which the paper has no counterpart for.
    const bool paper_row = s >= 1 && s <= 3;
    const std::string pp = s == 0      ? fmt("%.4f", kPaperCrPeakG)
                           : paper_row ? fmt("%.4f", kPaperCrPeakG * (1 - kPaperCr[s - 1] / 100))
                                       : "/";
    const std::string pr = paper_row ? fmt("%.1f %%", kPaperCr[s - 1]) : "/";
    const std::string pt = paper_row ? fmt("%.2f", kPaperCrTime[s - 1]) : "/";
    std::snprintf(line, sizeof line, "%-9s %34.4f  %8.1f %%  %14.3f  |  %14s  %9s  %10s\n",
                  m.shaper.c_str(), m.peak_residual_mps2 / kStandardGravity, red, m.settle_time_s,
                  pp.c_str(), pr.c_str(), pt.c_str());
    out.say(line);
    t4j.push_back({{"shaper", m.shaper},
                   {"peak_g", m.peak_residual_mps2 / kStandardGravity},
                   {"reduction", red / 100},
                   {"settle_s", m.settle_time_s},
                   {"settled", m.settled}});
    t4h += table_row({m.shaper, fmt("%.4f", m.peak_residual_mps2 / kStandardGravity),
                      s ? fmt("%.1f %%", red) : "/", fmt("%.3f", m.settle_time_s), pp, pr, pt});
  }
  out.results["table4"] = t4j;
  return t4h;
}

// Table 5's HTML rows and its means over the table.
struct Table5 {
  std::string t5h;
  double sum_ours = 0, sum_paper = 0, sum_physics = 0;
};

Table5 table5(const PaperPointRuns& runs, DemoOutput& out) {
  const std::vector<std::vector<MoveMetrics>>& t5runs = runs.runs;
  char line[512];
  out.say(
      "\nTable 5   q2..q5 [deg]   m    ZV %   ZVD %   EI %  | paper ZV %  ZVD %   EI %  | "
      "physics, 2 modes: ZVD %  EI %  EI2 %  | model %  model+zv %  | unshaped [m/s^2]\n");
  nlohmann::ordered_json t5 = nlohmann::ordered_json::array();
  std::string t5h =
      table_head({"θ2..θ5 [°]", "m [kg]", "ZV", "ZVD", "EI", "paper ZV", "paper ZVD", "paper EI",
                  "ZVD (physics, 2 modes)", "EI (physics, 2 modes)", "EI2 (physics, 2 modes)",
                  "model command", "model command + ZV", "unshaped peak [m/s²]"});
  double sum_physics = 0, sum_model = 0, worst_model = 1e9;
  double sum_ours = 0, sum_paper = 0;
  for (std::size_t i = 0; i < std::size(kPaperPoints); ++i) {
    const PaperPoint& p = kPaperPoints[i];
    const auto& r = t5runs[i];
    const double zv = 100 * reduction(r[0], r[1]), zvd = 100 * reduction(r[0], r[2]),
                 ei = 100 * reduction(r[0], r[3]);
    const double zvd2 = 100 * reduction(r[0], r[4]), ei2m = 100 * reduction(r[0], r[5]),
                 ei22 = 100 * reduction(r[0], r[6]);
    const double mc = 100 * reduction(r[0], r[7]), mczv = 100 * reduction(r[0], r[8]);
    sum_model += mc;
    worst_model = std::min(worst_model, mc);
    sum_ours += zv + zvd + ei;
    sum_physics += zvd2 + ei2m + ei22;
    sum_paper += p.zv_pct + p.zvd_pct + p.ei_pct;
    const std::string pose = fmt("%g", p.q_deg[1]) + "/" + fmt("%g", p.q_deg[2]) + "/" +
                             fmt("%g", p.q_deg[3]) + "/" + fmt("%g", p.q_deg[4]);
    std::snprintf(line, sizeof line,
                  "          %-14s %3.0f  %6.1f  %6.1f  %6.1f |    %6.2f  %6.2f  %6.2f  |  "
                  "%21.1f  %5.1f  %5.1f  |  %6.1f  %9.1f   |  %8.3f\n",
                  pose.c_str(), p.payload_kg, zv, zvd, ei, p.zv_pct, p.zvd_pct, p.ei_pct, zvd2,
                  ei2m, ei22, mc, mczv, r[0].peak_residual_mps2);
    out.say(line);
    t5.push_back({{"pose_deg", p.q_deg},
                  {"payload_kg", p.payload_kg},
                  {"unshaped_peak_mps2", r[0].peak_residual_mps2},
                  {"zv", zv / 100},
                  {"zvd", zvd / 100},
                  {"ei", ei / 100},
                  {"paper_zv", p.zv_pct / 100},
                  {"paper_zvd", p.zvd_pct / 100},
                  {"paper_ei", p.ei_pct / 100},
                  {"physics_zvd", zvd2 / 100},
                  {"physics_ei", ei2m / 100},
                  {"physics_ei2", ei22 / 100},
                  {"model", mc / 100},
                  {"model_zv", mczv / 100}});
    t5h += table_row({pose, fmt("%g", p.payload_kg), fmt("%.1f %%", zv), fmt("%.1f %%", zvd),
                      fmt("%.1f %%", ei), fmt("%.2f %%", p.zv_pct), fmt("%.2f %%", p.zvd_pct),
                      fmt("%.2f %%", p.ei_pct), fmt("%.1f %%", zvd2), fmt("%.1f %%", ei2m),
                      fmt("%.1f %%", ei22), fmt("%.1f %%", mc), fmt("%.1f %%", mczv),
                      fmt("%.3f", r[0].peak_residual_mps2)});
  }
  std::snprintf(line, sizeof line,
                "          mean over the table: paper's method on the twin %.1f %%, paper %.1f %%, "
                "physics two-mode %.1f %%, model command %.1f %% (worst %.1f %%)\n",
                sum_ours / 30, sum_paper / 30, sum_physics / 30, sum_model / 10, worst_model);
  out.say(line);
  out.results["table5"] = t5;
  return Table5{t5h, sum_ours, sum_paper, sum_physics};
}

// The report's section (b).
void cr16_html(const CrModels& m, const PaperPredictions& pred, const PaperPointRuns& runs,
               const std::string& t4h, const Table5& t5, DemoOutput& out) {
  const CalibrationDataset& ds = m.ds;
  const CrossValidationResult& cv = m.cv;
  const std::filesystem::path& nominal_path = m.nominal_path;
  const std::string& params_h = m.params_h;
  const std::string& t3h = pred.t3h;
  const std::vector<ModePrediction>& preds = pred.preds;
  const std::vector<MoveMetrics>& t4 = runs.runs[kTable4Point];
  const std::vector<std::vector<Shaper>>& t5shapers = runs.shapers;
  constexpr std::size_t t4i = kTable4Point;
  const std::string& t5h = t5.t5h;
  const double sum_ours = t5.sum_ours, sum_paper = t5.sum_paper, sum_physics = t5.sum_physics;
  out.html +=
      "<h2>(b) CR16 — calibration and pose model (Table 3)</h2>\n<p>Calibration on the twin: " +
      std::to_string(ds.samples.size()) +
      " stops of one long motion over the coarse grid (each approached by an excitation stroke "
      "of axes 1–3), identified from the noisy 26.7 kHz accelerometer (" +
      std::to_string(ds.identified_count()) +
      " identified); the quadratic model (log targets) fitted to them by least squares (5-fold "
      "CV frequency error median " +
      fmt("%.2f %%", 100 * cv.summary.errors.frequency.median) + ", P95 " +
      fmt("%.2f %%", 100 * cv.summary.errors.frequency.p95) +
      "). The physics model: the robot's modal analysis with its joint stiffnesses, mass scale "
      "and damping fitted by nonlinear least squares, started from a description whose values "
      "are off on purpose (" +
      nominal_path.filename().string() + "):</p>\n<table>" + params_h +
      "</table>\n<p>Predictions at the paper's points against the twin's modal truth.</p>\n"
      "<table>" +
      t3h + "</table>\n<h2>CR16 — one pose (Table 4)</h2>\n<table>" + t4h + "</table>\n" +
      figure(traces_plot("CR16 at 0/30/0/0/0/0°, 8 kg: residual acceleration", t4),
             "The CR16's residual acceleration at the Table 4 pose for every method: the "
             "paper's three shapers from the quadratic model, the physics model's two-mode "
             "shapers and its model commands, on a logarithmic axis.") +
      figure(sensitivity_plot("CR16 shapers (Table 4 pose): sensitivity", t5shapers[t4i],
                              preds[t4i].mode()),
             "Residual vibration left by each Table 4 shaper against the ratio of the real to "
             "the predicted first-mode frequency, at the predicted damping.") +
      "<h2>CR16 — the paper's ten poses (Table 5)</h2>\n<table>" + t5h + "</table>\n" + "<p>" +
      html_escape(fmt("Mean reduction: the paper's method on the twin %.1f %%", sum_ours / 30)) +
      html_escape(fmt(", the paper %.1f %%", sum_paper / 30)) +
      html_escape(fmt(", physics model with two-mode shapers %.1f %%.", sum_physics / 30)) +
      "</p>\n";
}

// (c) The same random moves with shapers from each model.
void random_poses(const DemoArgs& args, const CrModels& m, const PaperPredictions& pred,
                  std::size_t threads, DemoOutput& out) {
  const QuadraticPoseModel& model = m.model;
  const PhysicsPoseModel& physics = m.physics;
  const std::vector<ModePrediction>&preds = pred.preds, &ppreds = pred.ppreds;
  const std::vector<Mode>& truths = pred.truths;
  char line[512];
  // ---- (c) random poses ------------------------------------------------------------------
  // The same random moves (same seed) with shapers from each model: the quadratic model's one
  // mode (the paper's method), the physics model's two lowest modes (ours).
  const std::size_t n = args.quick ? 4 : 30;
  std::snprintf(line, sizeof line,
                "\n== (c) random-pose evaluation: %zu moves, payload 0-16 kg ==\n", n);
  out.say(line);
  EvaluationOptions eo;
  eo.poses = n;
  eo.seed = 2026;
  eo.threads = threads;
  eo.move.record_s = args.quick ? 1.5 : 4.0;
  eo.move.keep_trace = false;
  eo.progress = stderr_progress("evaluate", "moves");
  eo.modes = 1;
  out.say("-- quadratic model, shapers for its one mode --\n");
  const EvaluationResult ev = evaluate("cr16", model, eo);
  out.say(evaluation_text(ev));
  eo.modes = 2;
  out.say("\n-- physics model, shapers for its two lowest modes --\n");
  const EvaluationResult evp = evaluate("cr16", physics, eo);
  out.say(evaluation_text(evp));
  out.results["evaluation"] = evaluation_json(ev);
  out.results["evaluation_physics"] = evaluation_json(evp);

  Plot scatter;
  scatter.title = "Predicted vs twin modal truth: first-mode frequency";
  scatter.x_label = "twin modal truth [Hz]";
  scatter.y_label = "pose model prediction [Hz]";
  scatter.diagonal = true;
  PlotSeries sp{"quadratic, paper's points", {}, {}, "", true, 1.5};
  PlotSeries spp{"physics, paper's points", {}, {}, "", true, 1.5};
  for (std::size_t i = 0; i < preds.size(); ++i) {
    sp.x.push_back(truths[i].frequency_hz);
    sp.y.push_back(preds[i].frequency_hz);
    spp.x.push_back(truths[i].frequency_hz);
    spp.y.push_back(ppreds[i].frequency_hz);
  }
  PlotSeries se{"quadratic, random targets", {}, {}, "", true, 1.5};
  for (const EvaluationCase& c : ev.cases) {
    se.x.push_back(c.truth.frequency_hz);
    se.y.push_back(c.prediction.frequency_hz);
  }
  PlotSeries sep{"physics, random targets", {}, {}, "", true, 1.5};
  for (const EvaluationCase& c : evp.cases) {
    sep.x.push_back(c.truth.frequency_hz);
    sep.y.push_back(c.prediction.frequency_hz);
  }
  scatter.series = {sp, se, spp, sep};
  scatter.width_px = 680;
  scatter.height_px = 420;
  // What each method costs against what it removes: one point per method (median delay,
  // median and P10 reduction) on the physics model's random moves.
  Plot tradeoff;
  tradeoff.title = "Random moves: delay added against reduction (upper dot median, lower P10)";
  tradeoff.x_label = "median delay added to the move [s]";
  tradeoff.y_label = "reduction of the peak residual [%]";
  for (const ShaperSummary& s : evp.summary) {
    if (s.shaper == "none") continue;
    tradeoff.series.push_back(PlotSeries{s.shaper,
                                         {s.median_delay_s, s.median_delay_s},
                                         {100 * s.median_reduction, 100 * s.p10_reduction},
                                         method_colour(s.shaper),
                                         true,
                                         3.0});
    tradeoff.x_max =
        std::max(std::isnan(tradeoff.x_max) ? 0.0 : tradeoff.x_max, s.median_delay_s * 1.08 + 0.01);
    tradeoff.y_min =
        std::min(std::isnan(tradeoff.y_min) ? 100.0 : tradeoff.y_min, 100 * s.p10_reduction - 5);
  }
  tradeoff.x_min = 0;
  tradeoff.y_max = 100;
  tradeoff.width_px = 680;
  tradeoff.height_px = 420;
  auto summary_table = [&](const EvaluationResult& r) {
    std::string t = table_head({"shaper", "median reduction", "P10 reduction", "median delay [s]",
                                "median settle [s]", "unsettled"});
    for (const ShaperSummary& s : r.summary)
      t += table_row({s.shaper, fmt("%.1f %%", 100 * s.median_reduction),
                      fmt("%.1f %%", 100 * s.p10_reduction), fmt("%.3f", s.median_delay_s),
                      fmt("%.3f", s.median_settle_s), std::to_string(s.unsettled)});
    return t;
  };
  out.html +=
      "<h2>(c) Random poses and payloads</h2>\n<p>" + std::to_string(n) +
      " random moves to held-out poses (payload 0–16 kg, the same moves for both models). "
      "Quadratic model, shapers for its one mode (median frequency error at the targets " +
      fmt("%.2f %%", 100 * ev.median_frequency_error) + "):</p>\n<table>" + summary_table(ev) +
      "</table>\n<p>Physics model, shapers for its two lowest modes (median frequency error " +
      fmt("%.2f %%", 100 * evp.median_frequency_error) + "):</p>\n<table>" + summary_table(evp) +
      "</table>\n" +
      figure(scatter,
             "Each model's first-mode frequency against the twin's modal truth, at the paper's "
             "ten points and at the random targets: on the diagonal a prediction is exact.") +
      figure(tradeoff,
             "What each method costs against what it removes over the random moves: the median "
             "delay it adds, and the median (upper dot) and P10 (lower dot) reduction of the "
             "peak residual.");
}

// DIR/report.html and DIR/results.json.
void write_report(const DemoArgs& args, double wall, DemoOutput& out) {
  char line[512];
  out.results["wall_time_s"] = wall;
  out.results["quick"] = args.quick;
  std::snprintf(line, sizeof line, "\nwall time %.1f s; report: %s/report.html\n", wall,
                args.out.c_str());
  out.say(line);
  const std::string page =
      "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>settle demo</title>\n"
      "<style>body{font-family:sans-serif;max-width:1060px;margin:1em auto;color:#222}"
      "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px "
      "8px;text-align:right}th{background:#eee}svg{display:block;margin:.5em 0}"
      "figure{margin:1em 0}figcaption{font-size:.9em;color:#444;max-width:1000px}"
      "</style></head><body>\n<h1>settle demo: the paper's experiments on the digital twin</h1>"
      "\n<p>Residual = |a − a_rest| of the TCP accelerometer (" +
      fmt("%.0f ms", 1000 * MoveOptions{}.block_s) +
      " block average) after the "
      "commanded motion ends; times from the end of the unshaped command. Paper numbers from "
      "its Tables 1, 3, 4, 5. The pose model is fitted to the calibration run's identified "
      "stops, as on a real arm; the twin's modal truth is used only to score it.</p>\n" +
      out.html + "<p>" + html_escape(fmt("Wall time %.1f s.", wall)) + "</p>\n</body></html>\n";
  write_file_atomic(std::filesystem::path(args.out) / "report.html", page);
  write_file_atomic(std::filesystem::path(args.out) / "results.json", out.results.dump(2) + "\n");
}

void run_demo(const DemoArgs& args) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t threads = detail::thread_count(static_cast<unsigned>(args.threads));
  std::filesystem::create_directories(args.out);
  DemoOutput out;
  run_rig(args, out);
  const CrModels models = calibrate_and_fit(args, threads, out);
  const PaperPredictions pred = table3(models, out);
  const PaperPointRuns runs = run_paper_points(args, models, pred, threads);
  const std::string t4h = table4(runs, out);
  const Table5 t5 = table5(runs, out);
  cr16_html(models, pred, runs, t4h, t5, out);
  random_poses(args, models, pred, threads, out);
  write_report(args, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
               out);
}

}  // namespace

void register_demo(CLI::App& app) {
  auto args = std::make_shared<DemoArgs>();
  auto* cmd =
      app.add_subcommand("demo",
                         "The paper's experiments on the twin with ours beside them: tables, "
                         "DIR/report.html and DIR/results.json");
  cmd->add_option("--out", args->out, "Output folder")->capture_default_str();
  cmd->add_flag("--quick", args->quick, "Smaller grid, fewer and shorter runs (~30 s)");
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->callback([args] { run_demo(*args); });
}

}  // namespace settle::cli
